"""Tiers 1 and 3: curves, fits against Tables 6–8, the aggregate comparison, the MOVES export."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

import fleetsim
from fleetsim.aggregate import AverageVehicle
from fleetsim.aggregate.moves import moves_states
from fleetsim.analysis.fit import Objective, PathTarget, fit_hyperbola, rescale, score
from fleetsim.engine.timeline import build_timeline
from fleetsim.io.moves_export import evaluate_expression, parse_expression
from fleetsim.params import e77
from fleetsim.physics.hyperbola import Hyperbola
from fleetsim.physics.published import (
    DELTA_PRE_ENHANCED,
    DELTA_TIER2,
    MOVES_T1,
    PUBLISHED_CURVES,
)
from fleetsim.scenario import parse_scenario

from .conftest import SCENARIOS, park_drive_park, scenario_text


@pytest.fixture(scope="module")
def nonideal(tmp_path_factory):
    return fleetsim.run(SCENARIOS / "e77-nonideal.toml", tmp_path_factory.mktemp("r") / "n",
                        figures=False)


FRACTIONS = {
    "tier2": ([t.capacity_fraction for t in e77.TABLE4_TIER2_BREAKTHROUGH], 152.8),
    "tier1": ([t.capacity_fraction for t in e77.TABLE5_TIER1_BREAKTHROUGH], 134.6),
    "pre-enhanced": ([t.capacity_fraction for t in e77.TABLE5_TIER1_BREAKTHROUGH], 72.8),
}


def test_normalized_curves_equal_the_section_vi_formula(nonideal):
    curves = nonideal.curves
    for group, (f, k_bar) in FRACTIONS.items():
        c = curves[(curves.group == group) & (curves.source == "normalized")]
        x = c.tvg_g.to_numpy()
        expected = np.maximum(0.0, x[:, None] - np.asarray(f) * k_bar).mean(axis=1)
        np.testing.assert_allclose(c.tvv_g, expected, rtol=1e-9, atol=1e-12)


def test_fits_beat_tables_6_to_8_below_200_g(nonideal):
    fits = nonideal.fits
    norm = fits[fits.points == "normalized"]
    for group, name in (("tier2", "delta-tier2"), ("tier1", "delta-tier1"),
                        ("pre-enhanced", "delta-pre-enhanced")):
        ours = norm[(norm.group == group) & (norm.kind == "free")].iloc[0]
        published = norm[(norm.group == group) & (norm.kind == "published")].iloc[0]
        assert published.curve_name == name
        assert ours.rmse_g <= published.rmse_g
        assert ours.status == "ok" and ours.physical
        if group == "tier2":
            # Table 6 rises 1.10 g per g (unphysical); a physical curve pays for it below 200 g
            # (README: 0.44 g before the constraint, 0.58 g with it, Table 6 0.45 g).
            assert not published.physical and published.max_slope > 1.05
            assert ours.rmse_below_200g <= published.rmse_below_200g + 0.15
        else:
            assert ours.rmse_below_200g <= published.rmse_below_200g
        slope1 = norm[(norm.group == group) & (norm.kind == "slope1")].iloc[0]
        assert slope1.slope == pytest.approx(1.0, abs=1e-12)
    # The published rows score the published sets themselves: the report's slope of Table 6.
    assert norm[norm.curve_name == "delta-tier2"].slope.iloc[0] == pytest.approx(1.0996, abs=1e-4)


def test_published_score_is_recomputed_independently(nonideal):
    c = nonideal.curves
    c = c[(c.group == "tier2") & (c.source == "normalized")]
    err = DELTA_TIER2(c.tvg_g.to_numpy()) - c.tvv_g.to_numpy()
    low = c.tvg_g.to_numpy() < 200
    row = nonideal.fits.query("group == 'tier2' and points == 'normalized' and kind == 'published'")
    assert row.rmse_below_200g.iloc[0] == pytest.approx(np.sqrt(np.mean(err[low] ** 2)))
    assert row.max_abs_err_g.iloc[0] == pytest.approx(np.abs(err).max())


def test_fitter_reports_negative_discriminant():
    h = Hyperbola(1.0, -2.0, 1.0, -1.0, 0.0, 30.0)
    x = np.linspace(0, 100, 50)
    assert score(h, x, np.zeros_like(x)).negative_discriminant > 0
    # A fit on points that no real hyperbola through the data avoids: it must say so or be ok.
    x = np.linspace(0, 400, 81)
    fit = fit_hyperbola(x, np.maximum(0, x - 150.0) ** 1.02)
    if fit.score.negative_discriminant:
        assert fit.status.startswith("negative-discriminant")
    else:
        assert fit.status == "ok"


def test_fitted_hyperbola_recovers_a_published_set():
    x = np.linspace(0, 500, 201)
    # MOVES T1 rises 1.108 g per g in the end: only a fit without the physical constraint
    # (kept for comparisons) can recover it; with it, C = T1's 1.15 is held.
    fit = fit_hyperbola(x, MOVES_T1(x), capacity_g=137.5, physical=False)
    assert fit.score.max_abs_err_g < 0.05
    assert fit.hyperbola.C == MOVES_T1.C
    # Table 8 (MOVES T0) has asymptotic slope 1 and is physical: recovered under the constraint.
    fit = fit_hyperbola(x, DELTA_PRE_ENHANCED(x), capacity_g=72.8, c=DELTA_PRE_ENHANCED.C)
    assert fit.physical.ok and fit.hyperbola.C == 1.25
    assert fit.score.max_abs_err_g < 0.05


def _moves_path(days: int = 3) -> PathTarget:
    """MOVES' X path (warming steps and tail hours) of an average vehicle, as a run builds it;
    its daily target comes from MOVES' T1 curve."""
    tl = build_timeline(parse_scenario(scenario_text(days=days)))
    states = moves_states(AverageVehicle(10.5, 80.0, 0.35, 10.0, 0.0), tl, pressure_inhg=29.069)
    path = PathTarget(states, tl.step_day, tl.n_days, np.zeros(tl.n_days))
    return PathTarget(states, tl.step_day, tl.n_days, path.daily(MOVES_T1))


_PATH = _moves_path()


@settings(max_examples=60, deadline=None)
@given(curve=st.sampled_from(sorted(n for n, c in PUBLISHED_CURVES.items()
                                    if isinstance(c, Hyperbola))), stretch=st.floats(0.4, 2.5),
       nudge=st.lists(st.floats(-0.05, 0.05), min_size=6, max_size=6),
       slope_one=st.booleans(), with_path=st.booleans(), with_grid=st.booleans())
# The knee of MOVES' T1 stretched by 1.1 falls within 1e-14 g of the grid point x = 170 g:
# a kink at the point itself, which central differences alone took for a smooth row (CI).
@example(curve="moves-t1", stretch=1.1, nudge=[0.0] * 6, slope_one=True, with_path=False,
         with_grid=False)
def test_fit_jacobian_is_the_derivative_of_its_residuals(curve, stretch, nudge, slope_one,
                                                         with_path, with_grid):
    """The analytic Jacobian the fits use against central differences of the residuals, at a
    published set stretched and nudged (points around its knee, some below zero TVV and some
    with a negative discriminant). Only the rows where the function is smooth at the point are
    compared: there the differences with two steps agree, and so do the forward and backward
    ones; a kink (a clamp), even one exactly at a point, is left out."""
    h = rescale(PUBLISHED_CURVES[curve], stretch)
    try:
        h = Hyperbola(*(v * (1 + dv) for v, dv in zip(h.coefficients, nudge)))
    except ValueError:  # the nudge made it another conic
        assume(False)
    x = np.linspace(0.0, 600.0, 121)
    problem = Objective(x, MOVES_T1(x), h.C, slope_one, _PATH if with_path else None,
                        np.linspace(0.0, 1800.0, 61) if with_grid else None)
    p = (np.array([h.B, h.D, h.E, h.F]) if slope_one
         else np.array([h.A, h.B, h.D, h.E, h.F]))
    assume(np.all(problem.residuals(p) != 1e6))  # a finite curve
    analytic = problem.jacobian(p)

    def one_sided(step):
        """Forward and backward differences, each column's step relative to its parameter."""
        ahead, behind = np.empty_like(analytic), np.empty_like(analytic)
        at = problem.residuals(p)
        for j in range(len(p)):
            dp = np.zeros_like(p)
            dp[j] = step * max(abs(p[j]), 1e-3)
            ahead[:, j] = (problem.residuals(p + dp) - at) / dp[j]
            behind[:, j] = (at - problem.residuals(p - dp)) / dp[j]
        return ahead, behind

    (ahead_c, behind_c), (ahead, behind) = one_sided(1e-5), one_sided(1e-6)
    fine, coarse = (ahead + behind) / 2, (ahead_c + behind_c) / 2
    scale = np.abs(fine).max(axis=1, keepdims=True) + 1e-9
    # A kink exactly at the point (a clamp just reached: the knee on a grid point) gives
    # central differences of two steps that agree on half a slope; the two one-sided
    # differences tell it apart, so a row is smooth only where both tests say so.
    smooth = np.all((np.abs(coarse - fine) <= 1e-4 * scale)
                    & (np.abs(ahead - behind) <= 1e-3 * scale), axis=1)
    assert smooth.mean() > 0.8  # most rows are compared, so the test is not vacuous
    np.testing.assert_allclose(analytic[smooth], fine[smooth], rtol=1e-4,
                               atol=1e-4 * float(scale.max()))


def test_fit_jacobian_is_zero_where_the_curve_is_clamped():
    """Below the knee the curve is clamped at 0 TVV (the residual is flat there), and where the
    root's argument is negative the value is clamped and only the penalty moves."""
    x = np.array([0.0, 1.0, 2.0])
    h = MOVES_T1
    problem = Objective(x, np.zeros(3), h.C, False)
    jac = problem.jacobian(np.array([h.A, h.B, h.D, h.E, h.F]))
    assert np.all(MOVES_T1(x) == 0.0)
    assert np.all(jac[:3] == 0.0)


def _one_vehicle(events: str = "", vehicles: int = 1):
    text = scenario_text(events=events).replace("vehicles = 1", f"vehicles = {vehicles}")
    return fleetsim.run(parse_scenario(text), figures=False)


@pytest.mark.parametrize("vehicles", [1, 9])
def test_one_vehicle_per_vehicle_and_aggregate_agree_hourly(vehicles):
    events = park_drive_park(60, 0.5, 60)
    r = _one_vehicle(events, vehicles)
    h = r.fleet_hourly
    pv = h[h.method == "per-vehicle"].tvv_g.to_numpy()
    agg = h[h.method == "aggregate"].tvv_g.to_numpy()
    assert pv.sum() > 10  # it does vent
    np.testing.assert_allclose(agg, pv, rtol=1e-9, atol=1e-9)
    # X runs past the capacity while venting; the canister load is X clamped at K = 80 g.
    np.testing.assert_allclose(np.minimum(h[h.method == "aggregate"].load_g, 80.0),
                               h[h.method == "per-vehicle"].load_g, rtol=1e-9, atol=1e-9)


def test_mixed_fleet_aggregate_over_predicts_as_the_report_warns():
    r = fleetsim.run(SCENARIOS / "mixed-cars-pickups.toml", figures=False)
    c = r.comparison
    # Day 1: no vehicle's own canister is full, yet the average vehicle vents (IV.b).
    assert c.per_vehicle_tvv_g.iloc[0] == 0.0 and c.aggregate_tvv_g.iloc[0] > 1.0
    assert c.aggregate_tvv_g.sum() > 1.2 * c.per_vehicle_tvv_g.sum()
    assert np.allclose(c.diff_g, c.aggregate_tvv_g - c.per_vehicle_tvv_g)


def test_moves_export_parses_back_to_the_fitted_curve(nonideal):
    coeffs = pd.read_csv(nonideal.path / "cumtvvcoeffs.csv")
    assert list(coeffs.group) == ["tier2", "tier1", "pre-enhanced"]
    curves = nonideal.curves
    for _, row in coeffs.iterrows():
        h = parse_expression(row.tvvEquation)
        assert h.coefficients == pytest.approx(tuple(row[c] for c in "ABCDEF"), rel=1e-15)
        fit = curves[(curves.group == row.group) & (curves.source == "fit")]
        np.testing.assert_allclose(h(fit.tvg_g.to_numpy()), fit.tvv_g, rtol=1e-12, atol=1e-12)
        assert evaluate_expression(row.tvvEquation, 250.0) == pytest.approx(h(250.0))
        assert row.fit_points == "normalized"
        assert row.backPurgeFactor == pytest.approx(0.35)
        assert row.headspace_gal == pytest.approx(10.5)
    assert coeffs.averageCanisterCapacity.tolist() == pytest.approx([152.8, 134.6, 72.8])


def test_aggregate_published_runs_moves_t1(tmp_path):
    r = fleetsim.run(SCENARIOS / "moves-ld-2010-5day.toml", tmp_path / "m", figures=False)
    h = r.fleet_hourly
    pub = h[h.method == "aggregate-published"]
    assert len(pub) == 120
    # Day 1 vents MOVES_T1(X1) − MOVES_T1(0), X1 = the average vehicle's day-1 TVG.
    x1 = pub.tvg_g.to_numpy()[:24].sum()
    assert pub.tvv_g.to_numpy()[:24].sum() == pytest.approx(MOVES_T1(x1) - MOVES_T1(0.0),
                                                            rel=1e-9)
    assert "moves-t1" in PUBLISHED_CURVES


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 6), st.sets(st.sampled_from(["a_g", "b_g", "n"]))),
                min_size=1, max_size=6), st.integers(0, 2**31))
def test_rows_frame_is_the_concat_of_a_frame_per_part(parts, seed):
    """report.rows_frame equals pd.concat of one frame per part: column order, NaN where a
    part lacks a column, dtypes (text, int32, float) promoted as concat promotes them."""
    from fleetsim.analysis.report import rows_frame

    rng = np.random.default_rng(seed)
    rows = []
    for i, (n, extra) in enumerate(parts):
        row = {"method": [f"m{i}"] * n, "hour": np.arange(n, dtype=np.int32)}
        for key in sorted(extra):
            row[key] = (rng.integers(0, 9, n).astype(np.int32) if key == "n"
                        else rng.normal(size=n))
        rows.append(row)
    want = pd.concat([pd.DataFrame(r) for r in rows], ignore_index=True)
    pd.testing.assert_frame_equal(rows_frame(rows), want, check_exact=True)
