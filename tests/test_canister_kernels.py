"""Tier 2: the fused kernels do exactly what the NumPy canister functions do."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetsim.engine import kernels
from fleetsim.engine.results import REDUCTION_BLOCK, block_sums
from fleetsim.physics import canister


def _arrays(seed, n):
    rng = np.random.default_rng(seed)
    return (rng.uniform(0, 200, n), rng.uniform(1, 30, n), rng.uniform(0, 250, n),
            rng.uniform(0, 1, n))


def fleet(load, headspace=None, fuel=None, cap=None, weight=None, bp_index=None):
    """The kernels' fleet tuple (kernels.fleet_arrays); a kernel reads only its own members."""
    n = len(load)
    return kernels.fleet_arrays(
        load, np.ones(n) if headspace is None else headspace,
        np.zeros(n, np.uint8) if fuel is None else fuel,
        np.zeros(n, np.uint8) if bp_index is None else bp_index,
        np.ones(n) if cap is None else cap, np.ones(n) if weight is None else weight)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 3 * REDUCTION_BLOCK + 17), st.integers(1, 4))
def test_warm_hour_matches_numpy(seed, n, n_fuels):
    load0, headspace, cap, w = _arrays(seed, n)
    load0 = np.minimum(load0, cap)
    rng = np.random.default_rng(seed + 1)
    per_gal = rng.uniform(0, 3, n_fuels)
    fuel = rng.integers(0, n_fuels, n).astype(np.uint8)
    tvg = headspace * per_gal[fuel]
    expect_load, expect_tvv = canister.warm(load0, tvg, cap)

    load, daily = load0.copy(), np.full(n, 1.5)
    nb = -(-n // REDUCTION_BLOCK)
    b_tvg, b_tvv, b_load = np.zeros(nb), np.zeros(nb), np.zeros(nb)
    kernels.warm_hour(fleet(load, headspace, fuel, cap, w), per_gal, daily,
                      (REDUCTION_BLOCK, b_tvg, b_tvv, b_load))
    np.testing.assert_array_equal(load, expect_load)
    np.testing.assert_array_equal(daily, 1.5 + expect_tvv)
    np.testing.assert_allclose(b_tvv, block_sums(w * expect_tvv), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b_tvg, block_sums(w * tvg), rtol=1e-12)
    np.testing.assert_allclose(b_load, block_sums(w * expect_load), rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 2 * REDUCTION_BLOCK + 5), st.integers(1, 3))
def test_cool_hour_matches_numpy(seed, n, n_bp):
    load0, _, _, w = _arrays(seed, n)
    rng = np.random.default_rng(seed + 2)
    retained = canister.backpurge_factor(rng.uniform(0, 1, n_bp), 7.5, 40.0)
    idx = rng.integers(0, n_bp, n).astype(np.uint8)
    expect_load, expect_bp = canister.cool(load0, retained[idx])
    load, daily = load0.copy(), np.zeros(n)
    nb = -(-n // REDUCTION_BLOCK)
    b_bp, b_load = np.zeros(nb), np.zeros(nb)
    kernels.cool_hour(fleet(load, bp_index=idx, weight=w), retained, daily,
                      (REDUCTION_BLOCK, b_bp, b_load))
    np.testing.assert_array_equal(load, expect_load)
    np.testing.assert_array_equal(daily, expect_bp)
    np.testing.assert_allclose(b_bp, block_sums(w * expect_bp), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b_load, block_sums(w * expect_load), rtol=1e-12)


@given(st.integers(0, 2**32 - 1), st.integers(1, 5000), st.floats(0.0, 1.0))
def test_uniform_cooling_matches_numpy(seed, n, retained):
    load0 = np.random.default_rng(seed).uniform(0, 200, n)
    expect_load, expect_bp = canister.cool(load0, retained)
    load, daily = load0.copy(), np.full(n, 2.0)
    kernels.cool_hour_uniform(load, retained, daily)
    np.testing.assert_array_equal(load, expect_load)
    np.testing.assert_array_equal(daily, 2.0 + expect_bp)


def test_block_sums_do_not_depend_on_the_rest_of_the_array():
    # Chunk independence: a block's sum is the same whether it is computed alone or in a row.
    load0, headspace, cap, w = _arrays(3, 3 * REDUCTION_BLOCK)
    per_gal, fuel = np.array([0.7]), np.zeros(len(w), np.uint8)
    whole = [np.zeros(3) for _ in range(3)]
    kernels.warm_hour(fleet(load0.copy(), headspace, fuel, cap, w), per_gal, np.zeros(len(w)),
                      (REDUCTION_BLOCK, *whole))
    s = slice(REDUCTION_BLOCK, 2 * REDUCTION_BLOCK)
    part = [np.zeros(1) for _ in range(3)]
    kernels.warm_hour(fleet(load0[s].copy(), headspace[s], fuel[s], cap[s], w[s]), per_gal,
                      np.zeros(REDUCTION_BLOCK), (REDUCTION_BLOCK, *part))
    for a, b in zip(whole, part):
        assert a[1] == b[0]


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 2 * REDUCTION_BLOCK + 9))
def test_warm_hour_with_leaks_matches_numpy(seed, n):
    """A leaker sends k·TVG straight out and loads the rest (canister.leak, then warm)."""
    load0, headspace, cap, w = _arrays(seed, n)
    load0 = np.minimum(load0, cap)
    rng = np.random.default_rng(seed + 3)
    leak = np.where(rng.uniform(0, 1, n) < 0.3, 0.524, 0.0)
    per_gal = np.array([1.7])
    tvg = headspace * per_gal[0]
    to_canister, direct = canister.leak(tvg, leak)
    expect_load, expect_tvv = canister.warm(load0, to_canister, cap)
    load, daily = load0.copy(), np.zeros(n)
    nb = -(-n // REDUCTION_BLOCK)
    b_tvg, b_tvv, b_load = np.zeros(nb), np.zeros(nb), np.zeros(nb)
    kernels.warm_hour(fleet(load, headspace, np.zeros(n, np.uint8), cap, w), per_gal, daily,
                      (REDUCTION_BLOCK, b_tvg, b_tvv, b_load), leak)
    np.testing.assert_array_equal(load, expect_load)
    np.testing.assert_array_equal(daily, expect_tvv + direct)
    assert np.all(daily >= direct)
