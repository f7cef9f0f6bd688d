"""Tier 1: the aggregate (DELTA/MOVES) method against MOVES' worked case (MODEL.md §6)."""

import numpy as np
import pytest

from fleetsim.aggregate import AverageVehicle, moves_daily_x, run_aggregate
from fleetsim.engine.timeline import build_timeline
from fleetsim.physics.published import MOVES_T1
from fleetsim.physics.vapor import tank_vapor_generated
from fleetsim.scenario import parse_scenario

from .conftest import scenario_text

MOVES_X = [25.48, 44.90, 59.70, 70.98, 79.57]  # MODEL.md §6, days 1–5


def test_moves_daily_recurrence():
    tvg_day = tank_vapor_generated(9.0, 72.0, 96.0, headspace_gal=19.1 * 0.6, ethanol_pct=10.0)
    assert moves_daily_x(tvg_day, 137.5, 0.238, 5) == pytest.approx(MOVES_X, abs=0.006)


def test_hourly_aggregate_reproduces_the_daily_form():
    """Hour by hour, the X after each day's warming leg is MOVES' X_n."""
    s = parse_scenario(scenario_text(
        days=5, environment='diurnal = { min_f = 72.0, max_f = 96.0, shape = "triangle" }',
        fuel="rvp_psi = 9.0\nethanol_pct = 10.0", canister="backpurge_fraction = 0.238"))
    tl = build_timeline(s)
    vehicle = AverageVehicle(19.1 * 0.6, 137.5, 0.238, 9.0, 10.0)
    out = run_aggregate(vehicle, MOVES_T1, tl, pressure_inhg=29.069)
    peaks = out["load_g"][11::24]  # end of hour 12 of each day: the top of the warming leg
    assert peaks == pytest.approx(MOVES_X, abs=0.006)
    # TVV is the curve's increase: day 1 vents MOVES_T1(25.48) − MOVES_T1(0).
    day1 = out["tvv_g"][:24].sum()
    assert day1 == pytest.approx(MOVES_T1(peaks[0]) - MOVES_T1(0.0), rel=1e-9)
    # Mass drops out of X only through backpurge (X stays below K̄ here).
    np.testing.assert_allclose(np.cumsum(out["tvg_g"] - out["backpurge_g"]), out["load_g"],
                               rtol=1e-9)


def test_clamp_at_average_capacity_before_backpurge():
    # Report Figure 6: backpurge starts from the capacity, not from the vented total.
    s = parse_scenario(scenario_text(days=2))
    tl = build_timeline(s)
    g = tank_vapor_generated(10.0, 65.0, 105.0, headspace_gal=10.5)
    out = run_aggregate(AverageVehicle(10.5, 30.0, 0.35, 10.0, 0.0), lambda x: np.maximum(
        0.0, np.asarray(x) - 30.0), tl, pressure_inhg=29.069)
    assert out["load_g"][23] == pytest.approx(30.0 * 0.65)
    assert out["tvv_g"][:24].sum() == pytest.approx(g - 30.0)


@pytest.mark.parametrize("env", [
    'diurnal = { min_f = 65.0, max_f = 105.0, shape = "sine" }',
    'moves_zone = { state = "AZ", month = 7 }\ntank_temperature = "moves-cold-soak"',
    'moves_zone = { county = "17031", month = 8 }',
])
@pytest.mark.parametrize("convention", ["fleetsim", "moves"])
def test_batched_soak_paths_are_the_one_by_one_paths(env, convention):
    """Every soak start in one pass (aggregate/average.BATCHED) gives the bytes of walking
    each soak on its own timeline, the definition (soak_paths' loop)."""
    import dataclasses

    from fleetsim.aggregate import aggregate_states
    from fleetsim.aggregate.moves import moves_states

    path = {"fleetsim": aggregate_states, "moves": moves_states}[convention]
    tl = build_timeline(parse_scenario(scenario_text(days=4, environment=env)))
    vehicle = AverageVehicle(11.46, 60.0, 0.238, 9.0, 10.0)
    rng = np.random.default_rng(3)
    starts = np.unique(np.concatenate([[0, 1, 23, 24, 47, tl.n_steps - 1],
                                       rng.integers(0, tl.n_steps, 20)]))
    shares = np.zeros((tl.n_steps, tl.n_steps))
    shares[:, starts] = 1.0
    from fleetsim.aggregate import soak_paths

    batched = soak_paths(path, vehicle, tl, shares, pressure_inhg=29.92, initial_x_g=7.5)
    assert list(batched.starts) == list(starts)
    for i, k0 in enumerate(starts):
        soak = dataclasses.replace(tl, segments=(("park", int(k0), tl.n_steps),))
        one = path(vehicle, soak, pressure_inhg=29.92, initial_x_g=7.5 if k0 == 0 else 0.0)
        row = batched.row(i)
        assert set(one) == set(row)
        for key, values in one.items():
            np.testing.assert_array_equal(row[key], values, err_msg=f"{k0} {key}")
    assert batched.states["load_g"].max() > 10  # not vacuous
