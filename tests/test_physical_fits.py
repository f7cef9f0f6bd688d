"""Fits that are physical on random fleets (issue 21, Hypothesis): a fleet's curve is the mean
of ``max(0, x − t)`` over its vehicles' thresholds t (report IV.a), and every fit of it must
start at 0, never fall, never rise faster than X, with C held where it was put."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetsim.analysis.fit import fit_hyperbola, physical_check


@settings(max_examples=12)
@given(st.lists(st.floats(5.0, 300.0), min_size=3, max_size=60),
       st.sampled_from([1.15, 1.25, 1.9]), st.booleans())
def test_fits_of_random_fleets_are_physical_and_hold_c(thresholds, c, slope_one):
    t = np.array(thresholds)
    x = np.linspace(0.0, 2.5 * t.max(), 121)
    y = np.maximum(0.0, x[:, None] - t[None, :]).mean(axis=1)  # written out, not fleetsim's
    fit = fit_hyperbola(x, y, c=c, slope_one=slope_one, capacity_g=float(np.median(t)))
    h = fit.hyperbola
    assert h.C == c
    grid = np.linspace(0.0, 3.0 * x.max(), 2001)
    v = h(grid)
    assert v[0] <= 0.05
    assert np.diff(v).min() >= -1e-9
    assert (np.diff(v) / np.diff(grid)).max() <= 1.0 + 1e-9
    assert fit.physical.ok and physical_check(h, 3.0 * x.max()).ok
    assert not fit.status.startswith("unphysical")


def test_the_same_points_give_the_same_coefficients():
    """C fixed: the coefficients are one answer, not one of a family of scaled copies."""
    x = np.linspace(0.0, 400.0, 101)
    y = np.maximum(0.0, x[:, None] - np.array([60.0, 90.0, 150.0])[None, :]).mean(axis=1)
    a = fit_hyperbola(x, y).hyperbola.coefficients
    b = fit_hyperbola(x[::-1], y[::-1]).hyperbola.coefficients
    assert a[2] == b[2] == 1.15
    np.testing.assert_allclose(a, b, rtol=1e-4)  # the solver's tolerance, not a scaling
