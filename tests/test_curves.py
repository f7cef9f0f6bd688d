"""Tier 1–2: vehicle and fleet TVG–TVV curves (MODEL.md §4)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fleetsim.params import e77
from fleetsim.physics.curves import (
    TabulatedCurve,
    normalized_curve,
    threshold_sums,
    vehicle_curve,
    weighted_fleet_curve,
)


def test_vehicle_curve_is_zero_then_slope_one():
    assert list(vehicle_curve([0.0, 80.0, 100.0], 80.0)) == [0.0, 0.0, 20.0]


def test_weighted_curve_written_out():
    # Two vehicles, weights 1 and 3, capacities 50 and 100: at X = 120,
    # (1·70 + 3·20) / 4 = 32.5; at X = 75: (1·25) / 4 = 6.25.
    y = weighted_fleet_curve([75.0, 120.0], [50.0, 100.0], [1.0, 3.0])
    assert y == pytest.approx([6.25, 32.5])


@given(hnp.arrays(float, st.integers(1, 40), elements=st.floats(0, 400)),
       hnp.arrays(float, st.integers(1, 9), elements=st.floats(0, 800)))
def test_binned_evaluation_equals_the_direct_sum(caps, x):
    w = np.linspace(0.5, 2.0, len(caps))
    direct = (w * np.maximum(0.0, x[:, None] - caps)).sum(axis=1) / w.sum()
    np.testing.assert_allclose(weighted_fleet_curve(x, caps, w), direct, rtol=1e-9, atol=1e-9)


@given(hnp.arrays(float, st.integers(0, 60), elements=st.sampled_from([0.0, 10.0, 20.0, 35.5])
                  | st.floats(0, 100)),
       hnp.arrays(float, st.integers(1, 9), elements=st.sampled_from([10.0, 20.0])
                  | st.floats(0, 100)))
def test_threshold_sums_are_their_definition(thresholds, points):
    """Σ w and Σ w·t over the items with t < p, for every point (ties included: an item at
    exactly p does not count), item by item in order, as the definition adds them."""
    w = np.linspace(0.25, 3.0, len(thresholds))
    got = threshold_sums(points, thresholds, w)
    for k, p in enumerate(points):
        below = thresholds < p
        w_sum = wt_sum = 0.0
        for wi, ti in zip(w[below], thresholds[below]):
            w_sum += wi
            wt_sum += wi * ti
        assert got[0][k] == pytest.approx(w_sum, rel=1e-12, abs=1e-12)
        assert got[1][k] == pytest.approx(wt_sum, rel=1e-12, abs=1e-12)


def test_threshold_sums_compiled_and_numpy_paths_are_the_same_bytes(monkeypatch):
    from fleetsim.physics import curves

    rng = np.random.default_rng(5)
    pts = np.concatenate([rng.uniform(0, 300, 40), [50.0, 100.0, 100.0]])
    caps = np.concatenate([rng.normal(120, 30, 5000), np.full(50, 100.0), pts[:10], [np.nan]])
    w = rng.uniform(0, 2, len(caps))
    got = {}
    for name, limit in (("compiled", 0), ("numpy", 10**9)):
        monkeypatch.setattr(curves, "COMPILED_ITEMS", limit)
        got[name] = [a.tobytes() for a in threshold_sums(pts, caps, w)]
    assert got["compiled"] == got["numpy"]


@settings(max_examples=200, deadline=None)
@given(points=hnp.arrays(float, st.integers(1, 30),
                         elements=st.sampled_from([0.0, 1.0, 1.0 + 2**-40, 50.0, 1e6])
                         | st.floats(-10, 1e3)),
       items=hnp.arrays(float, st.integers(0, 80),
                        elements=st.sampled_from([0.0, 1.0, 1.0 + 2**-40, 50.0, 1e6, -5.0,
                                                  np.nan, np.inf, -np.inf])
                        | st.floats(-20, 2e3)),
       offset=st.sampled_from([0.0, 1e9]))
def test_the_compiled_bins_are_numpys_searchsorted_and_bincount(points, items, offset):
    """The compiled pass's lookup grid against NumPy, on what could trip it: ties with the
    points, points closer than the grid's rounding (an offset of 10^9 leaves 2^-40 apart
    unresolvable), repeated and single points, items outside the points, ±inf and NaN."""
    from fleetsim.physics.curves import _bin_by_first_point_above

    sorted_points = np.sort(points + offset)
    t, w = items + offset, np.linspace(0.5, 2.0, len(items))
    first = np.searchsorted(sorted_points, t, side="right")
    want_w = np.bincount(first, weights=w, minlength=len(points) + 1)
    want_wt = np.bincount(first, weights=w * t, minlength=len(points) + 1)
    got_w, got_wt = np.zeros(len(points) + 1), np.zeros(len(points) + 1)
    _bin_by_first_point_above(sorted_points, t, w, got_w, got_wt)
    assert got_w.tobytes() == want_w.tobytes()
    np.testing.assert_array_equal(got_wt, want_wt)  # NaN where an item is NaN or inf·w


def test_threshold_sums_add_up_over_batches():
    rng = np.random.default_rng(1)
    caps, w, pts = rng.uniform(0, 200, 1000), rng.uniform(0, 1, 1000), rng.uniform(0, 300, 17)
    whole = threshold_sums(pts, caps, w)
    parts = [threshold_sums(pts, caps[s], w[s]) for s in (slice(0, 333), slice(333, None))]
    for i in range(2):
        np.testing.assert_allclose(parts[0][i] + parts[1][i], whole[i], rtol=1e-12)


def test_tabulated_curve_only_where_tabulated():
    c = TabulatedCurve([3.0, 1.0, 2.0], [30.0, 10.0, 20.0])
    assert list(c(np.array([1.0, 3.0]))) == [10.0, 30.0]
    with pytest.raises(ValueError, match="not tabulated"):
        c(1.5)


def test_normalized_curve_equals_its_closed_form_on_table4():
    # MODEL.md §4: TVV(X) = mean_i max(0, X − f_i·K̄), K̄ = 152.8 g for Tier 2.
    f = np.array([t.capacity_fraction for t in e77.TABLE4_TIER2_BREAKTHROUGH])
    x = np.linspace(0, 600, 301)
    closed = np.maximum(0.0, x[:, None] - f * 152.8).mean(axis=1)
    np.testing.assert_allclose(normalized_curve(x, f, 152.8), closed, rtol=1e-9, atol=1e-12)


def test_ideal_fleet_curve_has_no_sharp_knee():
    # Figure 12: the weighted ideal fleet curve rises gradually, vehicle by vehicle.
    caps = [r.canister_g for r in e77.TABLE3_TIER2]
    x = np.linspace(0, 300, 301)
    slope = np.diff(weighted_fleet_curve(x, caps, 1.0))
    assert np.all(np.diff(slope) >= -1e-12)  # convex
    assert 0 < slope[100] < 1  # partly vented between the smallest and largest canister


@given(hnp.arrays(float, 10, elements=st.floats(0.1, 1.5)))
def test_curves_bounded_by_zero_and_tvg(f):
    x = np.linspace(0, 500, 51)
    for y in (normalized_curve(x, f, 120.0), weighted_fleet_curve(x, f * 120.0, 1.0)):
        assert np.all(y >= 0) and np.all(y <= x + 1e-9)
