"""The fits' batched objective and screening (issue 22: the fits solved together where they can
be): every start's residuals and Jacobian in one evaluation, equal to one start's at a time;
Levenberg–Marquardt steps of every start at once; and the root's least argument over the
constraint's range, found exactly."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetsim.analysis.fit import (
    Objective,
    fit_hyperbola,
    lowest_discriminant,
    physical_check,
    rescale,
    screen,
)
from fleetsim.physics.hyperbola import Hyperbola
from fleetsim.physics.published import DELTA_TIER2, MOVES_T1


def _params(h: Hyperbola) -> np.ndarray:
    return np.array([h.A, h.B, h.D, h.E, h.F])


def test_a_stack_of_starts_gives_each_start_its_own_residuals_and_jacobian():
    """Rows of residuals_many / jacobian_many are what one start alone gives, with the physical
    grid and a start whose curve is not finite (its row is the constant 1e6) among them."""
    x = np.linspace(0.0, 600.0, 121)
    problem = Objective(x, MOVES_T1(x), MOVES_T1.C, False, None, np.linspace(0.0, 1800.0, 201))
    starts = np.array([_params(MOVES_T1), _params(rescale(MOVES_T1, 1.3)),
                       _params(rescale(MOVES_T1, 0.7)), [np.nan, 0.0, 0.0, 0.0, 0.0]])
    many, jac = problem.residuals_many(starts), problem.jacobian_many(starts)
    assert many.shape[0] == jac.shape[0] == 4 and jac.shape[2] == 5
    for k, p in enumerate(starts):
        np.testing.assert_allclose(many[k], problem.residuals(p), rtol=1e-13, atol=0.0)
        np.testing.assert_allclose(jac[k], problem.jacobian(p), rtol=1e-13, atol=0.0)
    assert np.all(many[3] == 1e6) and np.all(jac[3] == 0.0)


def test_screen_lowers_every_start_and_finds_the_curve_the_points_lie_on():
    """Points on MOVES' T1 exactly, starts stretched away from it: no start's cost rises (a
    step is kept only where it lowers it), and the best start reaches T1 itself."""
    x = np.linspace(0.0, 600.0, 121)
    problem = Objective(x, MOVES_T1(x), MOVES_T1.C, False)
    starts = np.array([_params(rescale(MOVES_T1, s)) for s in (0.6, 0.9, 1.2, 1.6)])
    before = (problem.residuals_many(starts) ** 2).sum(axis=1)
    found, cost = screen(problem, starts, 40)
    assert np.all(cost <= before)
    assert cost.min() < 1e-10 * before.min()
    best = found[np.argmin(cost)]
    np.testing.assert_allclose(Hyperbola(best[0], best[1], MOVES_T1.C, *best[2:])(x),
                               MOVES_T1(x), atol=1e-4)


@settings(max_examples=200)
@given(st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6), st.floats(1.0, 500.0))
def test_lowest_discriminant_is_the_least_over_the_range(coefficients, x_max_g):
    """Against a dense grid written out here: the exact least is never above the grid's, and
    equals it within the grid's spacing (q is a quadratic: its error there is O(h²))."""
    a, b, c, d, e, f = (np.array([[v]]) for v in coefficients)
    x_star, q_star = lowest_discriminant(a, b, c, d, e, f, x_max_g)
    grid = np.linspace(0.0, x_max_g, 20001)
    q = (b * grid + e) ** 2 - 4.0 * c * (a * grid * grid + d * grid + f)
    assert 0.0 <= x_star[0, 0] <= x_max_g
    scale = float(np.abs(q).max()) + 1.0
    assert q_star[0, 0] <= q.min() + 1e-12 * scale
    assert q_star[0, 0] >= q.min() - 1e-6 * scale


#: A fit of that corner by an earlier screening: its root's argument is below 0 near 5 g.
_DIPS = Hyperbola(0.0016900088522754434, -1.1516888606262246, 1.15, -0.016834496707229623,
                  5.758374362772631, 0.04192226574270754)


def test_a_fit_whose_root_vanishes_inside_the_range_is_not_physical():
    """A conic whose root's argument dips below 0 between grid points meets its root with a
    vertical tangent there: physical_check says so, where its grid alone does not. The fit of
    a sharp corner (every threshold at 5 g, the case that showed it) holds a real root."""
    t = np.array([5.0, 5.0, 5.0])
    x = np.linspace(0.0, 12.5, 121)
    y = np.maximum(0.0, x[:, None] - t[None, :]).mean(axis=1)
    dips = _DIPS
    assert np.any(dips.discriminant(np.linspace(4.9, 5.1, 2001)) < 0)
    assert not physical_check(dips, 37.5).ok
    fit = fit_hyperbola(x, y, capacity_g=5.0)
    assert fit.physical.ok and fit.physical.min_discriminant >= 0.0
    assert fit.status == "ok"


def test_the_real_root_residual_has_the_jacobian_of_its_value():
    """The residual of the root's least argument against central differences, at a conic where
    it is active (the corner fit above, F raised) and one where it is not (DELTA Tier 2)."""
    x = np.linspace(0.0, 12.5, 121)
    deep = Hyperbola(*_DIPS.coefficients[:5], 0.3)  # well below 0: differences are smooth
    for h, active in ((deep, True), (DELTA_TIER2, False)):
        problem = Objective(x, np.maximum(0.0, x - 5.0), h.C, False, None,
                            np.linspace(0.0, 37.5, 201))
        p = _params(h)
        row = problem.jacobian(p)[-1]
        value = problem.residuals(p)[-1]
        assert (value > 0) == active
        numeric = np.array([(problem.residuals(p + dp)[-1] - problem.residuals(p - dp)[-1])
                            / (2 * dp[j]) for j, dp in enumerate(np.diag(1e-7 * np.maximum(
                                np.abs(p), 1e-3)))])
        np.testing.assert_allclose(row, numeric, rtol=1e-4, atol=1e-9)
