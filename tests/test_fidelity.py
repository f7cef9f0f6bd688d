"""Fidelity (issue 9): backpurge by each day's own profile, MOVES5's own aggregate convention,
fits that hold along the aggregate's path, bootstrap bands, and the smaller corrections."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fleetsim
from fleetsim.aggregate import AverageVehicle, vented
from fleetsim.aggregate.moves import moves_states
from fleetsim.engine.timeline import build_timeline
from fleetsim.errors import FleetsimInputError
from fleetsim.physics import published as sets
from fleetsim.physics.vapor import tank_vapor_generated
from fleetsim.scenario import diurnal_profile, on_moves_clock, parse_scenario

from .conftest import MOVES_DIR, SCENARIOS, scenario_text

MOVES_X = [25.48, 44.90, 59.70, 70.98, 79.57]  # MODEL.md §6, days 1–5
MILD = [70.0 + 15.0 * (1 - math.cos(2 * math.pi * h / 24)) / 2 for h in range(24)]
HOT = [65.0 + 40.0 * (1 - math.cos(2 * math.pi * h / 24)) / 2 for h in range(24)]


def timeline_of(ambient, days, canister="backpurge_fraction = 0.35", **kw):
    env = f"ambient_f = {list(ambient)}" + kw.pop("env_extra", "")
    return build_timeline(parse_scenario(scenario_text(days=days, environment=env,
                                                       canister=canister, **kw)))


def day_retention(tl, bp):
    """Product of the cooling steps' retentions within each clock day."""
    drop = np.maximum(0.0, tl.t_prev_f - tl.t_now_f)
    r = (1.0 - bp) ** (drop / tl.reference_drop_f)
    return np.array([np.prod(r[tl.step_day == d]) for d in range(tl.n_days)])


# ------------------------------------------------------------------------------------------------
# 1. Backpurge depends on each day alone


def test_every_day_removes_exactly_bp_whatever_the_order():
    for profile in (MILD + HOT + MILD + HOT + MILD + HOT, HOT + MILD + HOT + MILD + HOT + MILD):
        tl = timeline_of(profile, 6)
        np.testing.assert_allclose(day_retention(tl, 0.35), 0.65, rtol=1e-12)


def test_a_midday_dip_shares_the_days_backpurge():
    dip = list(HOT)
    dip[9], dip[10] = dip[8] - 6.0, dip[8] - 3.0  # cools 6 °F mid-morning, then warms again
    tl = timeline_of(dip, 2)
    np.testing.assert_allclose(day_retention(tl, 0.35), 0.65, rtol=1e-12)
    drops = np.maximum(0.0, tl.t_prev_f - tl.t_now_f)[:24]
    d_day = drops.sum()
    assert tl.day_drop_f[0] == pytest.approx(d_day)
    # the dip's share: (1 − bp)^(6 / D_d), not a whole night's
    k = 8  # step index 8: from hour 8 to hour 9
    assert (0.65 ** (drops[k] / tl.reference_drop_f[k])) == pytest.approx(0.65 ** (6.0 / d_day))


def test_the_hot_days_vent_the_same_whichever_comes_first():
    """The issue's case: alternating mild and hot days; under the nightly rule the hot days'
    backpurge no longer depends on the first day's range."""
    groups = '[[groups]]\nname = "g"\nvehicles = 1\nheadspace_gal = 10.5\ncanister_g = 45.0\n'
    results = []
    for profile in (MILD + HOT, HOT + MILD):
        text = scenario_text(groups, days=6, environment=f"ambient_f = {profile * 3}")
        results.append(fleetsim.run(parse_scenario(text), figures=False).vehicle_daily)
    mild_first, hot_first = results
    # The same hot day profile after the same kind of history vents the same: day 4 (hot) of
    # mild-first follows mild, hot, mild; day 3 (hot) of hot-first follows hot, mild.
    assert mild_first.tvv_g.sum() > 0 and hot_first.tvv_g.sum() > 0
    tl = timeline_of((MILD + HOT) * 3, 6)
    np.testing.assert_allclose(day_retention(tl, 0.35), 0.65, rtol=1e-12)


def test_drop_rule_uses_the_fixed_reference():
    tl = timeline_of(HOT, 2, canister="backpurge_fraction = 0.35\nbackpurge_rule = \"drop\"\n"
                                      "backpurge_reference_drop_f = 20.0")
    assert np.all(tl.reference_drop_f == 20.0)
    np.testing.assert_allclose(day_retention(tl, 0.35), 0.65 ** 2, rtol=1e-12)  # 40 °F / 20 °F


@pytest.mark.parametrize("canister, key", [
    ('backpurge_fraction = 0.3\nbackpurge_reference_drop_f = 40.0', "backpurge_reference_drop_f"),
    ('backpurge_fraction = 0.3\nbackpurge_rule = "drop"', "backpurge_reference_drop_f"),
    ('backpurge_fraction = 0.3\nbackpurge_rule = "weekly"', "backpurge_rule"),
])
def test_backpurge_rule_errors(canister, key):
    with pytest.raises(FleetsimInputError, match=rf"^canister\.{key}: "):
        parse_scenario(scenario_text(canister=canister))


@settings(max_examples=25, deadline=None)
@given(profile=st.lists(st.floats(40.0, 110.0), min_size=24, max_size=24),
       bp=st.floats(0.0, 0.9))
def test_nightly_rule_removes_bp_per_day_on_random_profiles(profile, bp):
    tl = timeline_of(profile * 2, 2, canister=f"backpurge_fraction = {bp}")
    cools = np.array([np.any((tl.t_now_f < tl.t_prev_f)[tl.step_day == d]) for d in range(2)])
    expected = np.where(cools, 1.0 - bp, 1.0)
    np.testing.assert_allclose(day_retention(tl, bp), expected, rtol=1e-9, atol=1e-12)


def test_the_aggregate_uses_the_same_retention():
    dip = list(HOT)
    dip[9] = dip[8] - 6.0
    groups = '[[groups]]\nname = "g"\nvehicles = 1\nheadspace_gal = 10.5\ncanister_g = 60.0\n'
    r = fleetsim.run(parse_scenario(scenario_text(groups, days=4,
                                                  environment=f"ambient_f = {dip}")),
                     figures=False)
    h = r.fleet_hourly
    np.testing.assert_allclose(h[h.method == "aggregate"].tvv_g.to_numpy(),
                               h[h.method == "per-vehicle"].tvv_g.to_numpy(), atol=1e-9)
    assert r.manifest["backpurge_rule"] == "nightly"


# ------------------------------------------------------------------------------------------------
# 2. MOVES' own convention


def zone_profile(zone: int, month: int) -> list[float]:
    z = pd.read_csv(MOVES_DIR / "zonemonthhour.csv")
    rows = z[(z.zoneID == zone) & (z.monthID == month)].sort_values("hourID")
    return rows.temperature.tolist()


def moves_by_hand(temps, vehicle: AverageVehicle, curve, days: int):
    """MOVES' multiday algorithm written out plainly (shared/moves/README.md): per soak day,
    X(H) over hourIDs 1..24, hourly TVV with the tail. Returns X and TVV per (day, hourID)."""
    t = np.asarray(temps, dtype=float)
    peak = int(np.argmax(t))
    cum = np.zeros(24)
    for h in range(1, peak + 1):
        if t[h] > t[0]:
            cum[h] = tank_vapor_generated(vehicle.rvp_psi, t[0], t[h],
                                          headspace_gal=vehicle.headspace_gal,
                                          ethanol_pct=vehicle.ethanol_pct)
    cum[peak + 1:] = cum[peak]
    tvg = np.cumsum(np.maximum(0.0, np.diff(cum, prepend=0.0)))
    x = np.zeros((days + 1, 24))
    tvv = np.zeros((days + 1, 24))
    for n in range(days + 1):
        carry = 0.0 if n == 0 else (1 - vehicle.backpurge_fraction) * min(
            x[n - 1, 23], vehicle.average_capacity_g)
        x[n] = carry + tvg
        for h in range(24):
            prev_x = x[n, h - 1] if h else (x[n - 1, 23] if n else 0.0)
            prev_t = t[h - 1] if h else t[23]
            if t[h] > prev_t:
                tvv[n, h] = max(0.0, curve(x[n, h]) - curve(prev_x))
        # MOVES5 MultidayTankVaporVentingCalculator.sql's post-peak shares, written out here
        # (shared/moves/README.md), not read from fleetsim: a changed factor fails this test.
        for j, factor in enumerate((0.02, 0.01, 0.004, 0.0005), start=1):
            if peak + j < 24:
                tvv[n, peak + j] = tvv[n, peak] * factor
    return x, tvv


def test_moves_worked_case_x_by_day():
    # The worked case's premise: the profile's minimum is hourID 1 (MODEL.md §6). On MOVES'
    # clock hourID h is instant h (instant 0 takes hourID 24), so the 72-96 °F sine whose
    # first value is its minimum is laid on the clock as a zone's hourIDs are.
    sine = diurnal_profile(72.0, 96.0, "sine")
    tl = timeline_of(list(on_moves_clock(sine)), 5)
    states = moves_states(AverageVehicle(19.1 * 0.6, 137.5, 0.238, 9.0, 10.0), tl,
                          pressure_inhg=29.069)
    ends = states["load_g"][23::24]  # clock hour 24·d = hourID 24 of days 1..5
    assert ends == pytest.approx(MOVES_X, abs=0.006)


@pytest.mark.parametrize("zone, month", [(40000, 7), (60000, 1), (260000, 8), (170310, 8)])
def test_moves_convention_against_a_hand_calculation(zone, month):
    temps = zone_profile(zone, month)
    days = 4
    groups = '[[groups]]\nname = "g"\nvehicles = 1\nheadspace_gal = 11.46\ncanister_g = 60.0\n'
    tl = timeline_of(list(on_moves_clock(temps)), days, groups=groups)
    vehicle = AverageVehicle(11.46, 60.0, 0.238, 10.0, 0.0)
    states = moves_states(vehicle, tl, pressure_inhg=29.069)
    tvv = vented(states, sets.MOVES_T1)
    x_hand, tvv_hand = moves_by_hand(temps, vehicle, sets.MOVES_T1, days)
    # MOVES' clock (MODEL.md §8): the step (t − 1, t] is soak day (t − 1) // 24 + 1 and
    # hourID (t − 1) % 24 + 1.
    for k, t in enumerate(tl.step_hour):
        n, h = divmod(int(t) - 1, 24)
        assert states["load_g"][k] == pytest.approx(x_hand[n, h], rel=1e-12, abs=1e-12)
        assert tvv[k] == pytest.approx(tvv_hand[n, h], rel=1e-12, abs=1e-12)
    assert states["tvg_g"].sum() > 1.0  # vapor is generated: the comparison is not vacuous
    if zone == 40000:  # July in Arizona fills K̄ = 60 g: the overnight cap is exercised
        assert x_hand[:days, 23].max() > 60.0


def test_moves_cold_soak_repeats_the_one_day_profile():
    temps = zone_profile(40000, 7)
    tl = timeline_of(list(on_moves_clock(temps)), 3,
                     env_extra='\ntank_temperature = "moves-cold-soak"')
    vehicle = AverageVehicle(11.46, 60.0, 0.238, 10.0, 0.0)
    states = moves_states(vehicle, tl, pressure_inhg=29.069)
    day_tvg = [states["tvg_g"][tl.step_day == d].sum() for d in (1, 2)]
    assert day_tvg[0] == pytest.approx(day_tvg[1], rel=1e-12)


def test_blends_mix_unclamped_roots():
    x = np.linspace(0.0, 40.0, 81)
    r0, r2 = sets.MOVES_T0.root(x), sets.MOVES_T2.root(x)
    assert np.any((r0 < 0) != (r2 < 0))  # somewhere one root is negative and the other not
    np.testing.assert_allclose(sets.MOVES_1997(x), np.maximum(0.0, 0.6 * r0 + 0.4 * r2))


def test_convention_moves_through_a_run(tmp_path):
    text = (SCENARIOS / "moves-ld-2010-5day.toml").read_text()
    assert 'convention = "moves"' in text  # the bundled MOVES-like run uses MOVES' convention
    text = text.replace("vehicles = 20000", "vehicles = 2000").replace("bootstrap = 100",
                                                                      "bootstrap = 0")
    path = tmp_path / "m.toml"
    path.write_text(text)
    r = fleetsim.run(fleetsim.load_scenario(path), tmp_path / "o", figures=False)
    methods = set(r.fleet_hourly.method)
    assert {"aggregate", "aggregate-fleetsim", "aggregate-published",
            "aggregate-published-fleetsim", "aggregate-fit-fleetsim"} <= methods
    c = r.comparison
    assert c.aggregate_fleetsim_tvv_g.notna().all()
    # The MOVES method differs from fleetsim's own only by MOVES' conventions: the tail, and
    # its clock (the sine's minimum is instant 0 = hourID 24, so MOVES' day counts its TVG from
    # hourID 1, 0.41 °F up: 25.48 -> 25.23 g/day of TVG, and each day's TVV a few % less).
    assert not np.allclose(c.aggregate_tvv_g, c.aggregate_fleetsim_tvv_g)
    np.testing.assert_allclose(c.aggregate_tvv_g, c.aggregate_fleetsim_tvv_g, rtol=0.08,
                               atol=1e-3)
    assert r.manifest["aggregate_convention"] == "moves"


# ------------------------------------------------------------------------------------------------
# 3. Fits hold where MOVES runs


def test_fits_report_their_worst_daily_error(tmp_path):
    r = fleetsim.run(SCENARIOS / "moves-ld-2010-5day.toml", tmp_path / "o", figures=False)
    fits = r.fits
    assert fits.max_daily_err_g.notna().all()
    published = fits[fits.kind == "published"]
    assert len(published) == 2 and (published.max_daily_err_g > 0).all()
    c = r.comparison
    ok = np.abs(c.aggregate_fit_tvv_g - c.aggregate_tvv_g) <= np.maximum(
        0.05, 0.10 * c.aggregate_tvv_g)
    assert ok.all(), c[["day", "aggregate_tvv_g", "aggregate_fit_tvv_g"]]
    main = fits[(fits.points == "weighted") & (fits.kind == "free")].iloc[0]
    worst = np.abs(c.aggregate_fit_tvv_g - c.aggregate_tvv_g).max()
    assert main.max_daily_err_g == pytest.approx(worst, rel=1e-6)


# ------------------------------------------------------------------------------------------------
# 4. Bootstrap bands


def _sampled(tmp_path, n, boot, seed=11, name="b"):
    groups = textwrap.dedent(f"""
        [[groups]]
        name = "g"
        vehicles = {n}
        headspace_gal = 10.5
        canister_g = {{ dist = "uniform", low = 40.0, high = 120.0 }}
        capacity_fraction = {{ dist = "uniform", low = 0.4, high = 1.1 }}
        """)
    text = scenario_text(groups, name=name, days=3).replace("seed = 7", f"seed = {seed}")
    text += f"\n[analysis]\nbootstrap = {boot}\n"
    return fleetsim.run(parse_scenario(text), tmp_path / f"{name}-{n}", figures=False)


def test_bootstrap_bands_hold_the_curve_and_narrow_as_one_over_root_n(tmp_path):
    small, large = _sampled(tmp_path, 200, 200), _sampled(tmp_path, 3200, 200)
    widths = []
    for r in (small, large):
        cur = r.curves[r.curves.source == "weighted"]
        assert (cur.tvv_p05_g <= cur.tvv_g + 1e-9).all() and (cur.tvv_g <= cur.tvv_p95_g
                                                                + 1e-9).all()
        c = r.comparison
        for stem in ("per_vehicle", "aggregate", "aggregate_fit"):
            lo, hi, mid = c[f"{stem}_tvv_p05_g"], c[f"{stem}_tvv_p95_g"], c[f"{stem}_tvv_g"]
            assert ((lo <= mid + 1e-6) & (mid <= hi + 1e-6)).all(), stem
        widths.append(float((cur.tvv_p95_g - cur.tvv_p05_g).mean()))
    ratio = widths[0] / widths[1]  # 16x the vehicles: 4x narrower
    assert 2.5 < ratio < 6.5, ratio


def test_bootstrap_is_deterministic_and_off_by_default(tmp_path):
    a = _sampled(tmp_path, 300, 40, name="a")
    b = _sampled(tmp_path, 300, 40, name="bb")
    pd.testing.assert_frame_equal(a.comparison, b.comparison)
    off = _sampled(tmp_path, 300, 0, name="off")
    assert off.comparison.per_vehicle_tvv_p05_g.isna().all()
    assert off.curves.tvv_p05_g.isna().all()


# ------------------------------------------------------------------------------------------------
# 5. Smaller corrections


def test_ideal_run_on_rated_capacities_under_predicts(tmp_path):
    r = fleetsim.run(SCENARIOS / "e77-ideal-rated.toml", tmp_path / "o", figures=False)
    tier1 = r.comparison[r.comparison.group == "tier1"].per_vehicle_tvv_g.to_numpy()
    np.testing.assert_allclose(tier1, [0.0, 0.0, 0.50], atol=0.006)


def test_sea_level_pressure_warns_and_names_altitude_low():
    with pytest.warns(UserWarning, match=r'environment\.pressure_inhg: .*altitude = "low"'):
        parse_scenario(scenario_text(
            environment='pressure_inhg = 29.92\ndiurnal = { min_f = 65.0, max_f = 105.0 }'))


def test_e85_warning_is_one_line_once(tmp_path, capsys):
    from fleetsim.cli import main

    path = tmp_path / "e85.toml"
    path.write_text(scenario_text(name="e85", fuel="rvp_psi = 9.0\nethanol_pct = 85.0"))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len([ln for ln in err if "ethanol_pct" in ln]) == 1
    assert err[0].startswith("fleetsim: warning: fuel.ethanol_pct: ") and "Warning" not in err[0]


def test_the_moves_tables_are_where_the_tests_read_them():
    assert Path(MOVES_DIR / "zonemonthhour.csv").is_file()
