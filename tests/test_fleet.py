"""Tier 2: sampling the fleet — distributions, bounds, correlation, chunk independence."""

import math
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import ndtr

from fleetsim.draws import SAMPLING_BLOCK, block_draws
from fleetsim.fleet import build_fleet, plan_fleet, standard_normal_cdf
from fleetsim.scenario import parse_scenario

from .conftest import scenario_text


def fleet(attrs: str, n: int = 40_000, seed: int = 11):
    group = textwrap.dedent(f"""
        [[groups]]
        name = "g"
        vehicles = {n}
        """) + textwrap.dedent(attrs)
    return build_fleet(parse_scenario(scenario_text(group).replace("seed = 7", f"seed = {seed}")))


def test_distributions_have_their_moments():
    f = fleet("""
        tank_gal = { dist = "normal", mean = 19.1, sd = 3.0 }
        canister_g = { dist = "lognormal", mean = 140.0, sd = 35.0 }
        capacity_fraction = { dist = "uniform", low = 0.4, high = 1.1 }
        rvp_psi = { dist = "empirical", values = [7.0, 9.0], weights = [1, 3] }
        """)
    n = len(f)
    assert f.tank_gal.mean() == pytest.approx(19.1, abs=4 * 3.0 / np.sqrt(n))
    assert f.tank_gal.std() == pytest.approx(3.0, rel=0.03)
    # lognormal: mean and sd are of the variable itself (docs), and it stays positive
    assert f.canister_g.mean() == pytest.approx(140.0, rel=0.01)
    assert f.canister_g.std() == pytest.approx(35.0, rel=0.04)
    assert f.canister_g.min() > 0
    assert f.capacity_fraction.min() >= 0.4 and f.capacity_fraction.max() <= 1.1
    assert f.capacity_fraction.mean() == pytest.approx(0.75, abs=0.01)
    assert np.mean(f.rvp_psi == 9.0) == pytest.approx(0.75, abs=0.01)
    assert set(np.unique(f.rvp_psi)) == {7.0, 9.0}
    np.testing.assert_allclose(f.headspace_gal, f.tank_gal * 0.6)  # default fill 0.4
    assert f.weight.sum() == pytest.approx(1.0)


def test_min_max_clip():
    f = fleet('tank_gal = { dist = "normal", mean = 19.1, sd = 6.0, min = 12.0, max = 25.0 }\n'
              "canister_g = 100.0\n")
    assert f.tank_gal.min() == 12.0 and f.tank_gal.max() == 25.0


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_tank_canister_correlation(rho):
    f = fleet(f"""
        tank_gal = {{ dist = "normal", mean = 19.1, sd = 3.0 }}
        canister_g = {{ dist = "normal", mean = 140.0, sd = 25.0 }}
        tank_canister_correlation = {rho}
        """)
    r = np.corrcoef(f.tank_gal, f.canister_g)[0, 1]
    assert r == pytest.approx(rho, abs=0.02)


def test_vehicles_do_not_depend_on_chunking():
    s = parse_scenario(scenario_text(textwrap.dedent(f"""
        [[groups]]
        name = "g"
        vehicles = {2 * SAMPLING_BLOCK + 123}
        tank_gal = {{ dist = "normal", mean = 19.1, sd = 3.0 }}
        canister_g = {{ dist = "uniform", low = 60.0, high = 200.0 }}
        """)))
    plan = plan_fleet(s)
    whole = plan.build(0, 0, plan.sizes[0])
    for start, stop in ((0, 7), (SAMPLING_BLOCK - 3, SAMPLING_BLOCK + 5),
                        (2 * SAMPLING_BLOCK, plan.sizes[0])):
        part = plan.build(0, start, stop)
        np.testing.assert_array_equal(part.tank_gal, whole.tank_gal[start:stop])
        np.testing.assert_array_equal(part.canister_g, whole.canister_g[start:stop])
        np.testing.assert_array_equal(part.vehicle_id, np.arange(start, stop))


def test_different_seeds_differ_same_seed_repeats():
    a = fleet('tank_gal = { dist = "normal", mean = 19.1, sd = 3.0 }\ncanister_g = 100.0\n',
              n=100, seed=1)
    b = fleet('tank_gal = { dist = "normal", mean = 19.1, sd = 3.0 }\ncanister_g = 100.0\n',
              n=100, seed=1)
    c = fleet('tank_gal = { dist = "normal", mean = 19.1, sd = 3.0 }\ncanister_g = 100.0\n',
              n=100, seed=2)
    np.testing.assert_array_equal(a.tank_gal, b.tank_gal)
    assert not np.array_equal(a.tank_gal, c.tank_gal)


def test_group_weights_normalise_over_groups():
    groups = textwrap.dedent("""
        [[groups]]
        name = "a"
        weight = 3.0
        vehicles = 10
        tank_gal = 19.1
        canister_g = 100.0
        [[groups]]
        name = "b"
        weight = 1.0
        vehicles = 40
        tank_gal = 12.0
        canister_g = 60.0
        """)
    f = build_fleet(parse_scenario(scenario_text(groups)))
    assert f.weight[:10].sum() == pytest.approx(0.75) and f.weight[10:].sum() == pytest.approx(0.25)
    assert list(f.vehicle_id) == list(range(50))


def test_standard_normal_cdf_at_known_quantiles():
    """Φ at the textbook quantiles: Φ(0) = 1/2, Φ(±1.959963984540054) = 0.975 / 0.025, and
    the tail Φ(−10) = 7.6198530241605261e-24 (the tabulated value, e.g. Abramowitz & Stegun
    26.2.2 with Q(10))."""
    z = np.array([0.0, 1.959963984540054, -1.959963984540054, -10.0, np.nan])
    got = standard_normal_cdf(z)
    np.testing.assert_allclose(got[:4], [0.5, 0.975, 0.025, 7.619853024160527e-24], rtol=1e-14)
    assert math.isnan(got[4])
    assert standard_normal_cdf(np.array([np.inf, -np.inf])).tolist() == [1.0, 0.0]


@given(st.lists(st.floats(-37.0, 37.0), min_size=1, max_size=50))
def test_standard_normal_cdf_is_scipys_ndtr(zs):
    """The compiled Φ against SciPy's ``ndtr`` (Cephes), which it replaces for sampling: one
    unit of double rounding absolute, 1e-13 relative down to 1e-300."""
    z = np.array(zs)
    got, want = standard_normal_cdf(z), ndtr(z)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)
    assert np.all(np.abs(got - want) <= np.finfo(float).eps)
    assert np.all((got >= 0) & (got <= 1))


def test_load_compiled_loads_the_kernel_a_run_calls():
    """The command loads Φ's kernel with its imports (fleet.load_compiled): the signature it
    loads is the one sampling calls (float64 C arrays), so the first chunk finds it loaded
    instead of compiling another."""
    from fleetsim import fleet

    fleet.load_compiled()
    loaded = set(fleet._fill_ndtr.signatures)
    standard_normal_cdf(np.linspace(-3.0, 3.0, 7).reshape(7, 1)[:, 0])  # a strided column
    assert len(loaded) == 1 and set(fleet._fill_ndtr.signatures) == loaded


#: The draws block_draws is given (fleet attributes, MOVES sample days, fuels and leaks).
DRAWS = {"standard_normal": lambda rng, n: rng.standard_normal((n, 5)),
         "random_days": lambda rng, n: rng.random((n, 4, 2)),
         "random": lambda rng, n: rng.random(n)}


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(sorted(DRAWS)), st.integers(0, 3 * SAMPLING_BLOCK),
       st.integers(1, 2 * SAMPLING_BLOCK), st.integers(0, 2**31))
def test_block_draws_are_the_whole_blocks_draws_whichever_vehicles_are_asked(kind, start, n,
                                                                            seed):
    """The last block drawn only as far as it is needed gives the whole block's draws of
    those vehicles: each block drawn whole from its own SeedSequence, written out here."""
    draw, stop = DRAWS[kind], start + n
    whole = np.concatenate([
        draw(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(9, b))),
             SAMPLING_BLOCK) for b in range(stop // SAMPLING_BLOCK + 1)])
    got = block_draws(seed, (9,), start, stop, draw)
    assert np.array_equal(got, whole[start:stop])
