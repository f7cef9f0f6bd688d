"""MOVES' clock (MODEL.md §8, shared/moves/README.md "MOVES' clock").

hourID h of zoneMonthHour is the hour from h − 1 to h o'clock; a trip whose key-on is minute m
of its day runs in hourID floor(m/60) + 1. On the run's clock the park step (t − 1, t] is
hourID ((t − 1) mod 24) + 1 and the temperature at instant t is that hourID's (instant 0 takes
hourID 24). The zone's values below are read straight from the bundled zoneMonthHour table.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.engine.timeline import build_timeline
from fleetsim.physics import tank_temperature
from fleetsim.scenario import parse_scenario

from .conftest import MOVES_DIR, scenario_text

ZONE = 'moves_zone = { state = "AZ", month = 7 }'


def az_july() -> list[float]:
    z = pd.read_csv(MOVES_DIR / "zonemonthhour.csv")
    rows = z[(z.zoneID == 40000) & (z.monthID == 7)].sort_values("hourID")
    assert list(rows.hourID) == list(range(1, 25))
    return rows.temperature.astype(float).tolist()


def test_instant_t_carries_hour_id_t():
    temps = az_july()  # temps[h - 1] is hourID h's
    tl = build_timeline(parse_scenario(scenario_text(days=2, environment=ZONE)))
    assert tl.ambient_f[0] == temps[23]  # instant 0 takes hourID 24
    for t in range(1, 49):
        hour_id = (t - 1) % 24 + 1
        assert tl.ambient_f[t] == temps[hour_id - 1]
    np.testing.assert_array_equal(tl.moves_hour_id, (np.arange(1, 49) - 1) % 24 + 1)


def test_a_trip_from_11_to_12_skips_hour_id_12(tmp_path):
    """keyOn minute 660 for 60 minutes is MOVES' hourID 12: the step it skips is the one whose
    end carries hourID 12's temperature, and every hourly row says it is hourID 12."""
    temps = az_july()
    (tmp_path / "car.csv").write_text("vehicle_id,headspace_gal,canister_g\ncar,10.5,45.0\n")
    (tmp_path / "trips.csv").write_text("vehicle_id,day,start_min,duration_min\ncar,1,660,60\n")
    text = scenario_text('[[groups]]\nname = "g"\ntable = "car.csv"\n', days=1,
                         environment=ZONE)
    text += '\n[activity]\ntrips = "trips.csv"\n'
    (tmp_path / "s.toml").write_text(text)
    r = fleetsim.run(fleetsim.load_scenario(tmp_path / "s.toml"), tmp_path / "o",
                     figures=False, hourly_vehicles=True)
    h = r.fleet_hourly[r.fleet_hourly.method == "per-vehicle"]
    np.testing.assert_array_equal(h.moves_hour_id, np.arange(1, 25))
    np.testing.assert_array_equal(h.ambient_f, temps)  # hourID h's temperature at its step's end
    skipped = h[h.parked_share == 0]
    assert list(skipped.moves_hour_id) == [12]
    assert list(skipped.hour) == [12]
    assert skipped.ambient_f.iloc[0] == temps[11]
    assert h.set_index("moves_hour_id").tvg_g[12] == 0.0
    # The warm morning hour before it does generate vapor: the skipped step is not vacuous.
    assert h.set_index("moves_hour_id").tvg_g[11] > 0.0
    vh = pd.read_parquet(tmp_path / "o" / "vehicle_hourly.parquet")
    np.testing.assert_array_equal(vh.moves_hour_id, (vh.hour - 1) % 24 + 1)
    assert vh.loc[vh.moves_hour_id == 12, "tvg_g"].iloc[0] == 0.0


def test_moves_convention_rows_carry_moves_tank_temperature(tmp_path):
    """Under convention = "moves", the aggregate rows' tank_f is MOVES' own: each day's
    cold-soak recurrence started afresh at hourID 1 (hand-run here with the same function on
    the zone's 24 values and the next day's hourID 1), not the per-vehicle continuous one."""
    temps = az_july()
    text = scenario_text('[[groups]]\nname = "g"\nvehicles = 50\nheadspace_gal = 10.5\n'
                         'canister_g = 80.0\n', days=2,
                         environment=ZONE + '\ntank_temperature = "moves-cold-soak"',
                         extra='[aggregate]\nconvention = "moves"\n')
    (tmp_path / "s.toml").write_text(text)
    r = fleetsim.run(fleetsim.load_scenario(tmp_path / "s.toml"), tmp_path / "o",
                     figures=False)
    fh = r.fleet_hourly
    day = tank_temperature.moves_cold_soak(np.array(temps + temps[:1]))[:24]
    agg = fh[fh.method == "aggregate"].tank_f.to_numpy()
    np.testing.assert_allclose(agg, np.tile(day, 2), rtol=0, atol=1e-12)
    pv = fh[fh.method == "per-vehicle"].tank_f.to_numpy()
    assert np.abs(pv - agg).max() > 1e-3  # the continuous recurrence differs: not vacuous
    own = fh[fh.method == "aggregate-fleetsim"].tank_f.to_numpy()
    np.testing.assert_array_equal(own, pv)


@pytest.mark.parametrize("hour", [1, 13, 24])
def test_hour_id_rule_on_every_hourly_table(tmp_path, hour):
    tl = build_timeline(parse_scenario(scenario_text(days=3, environment=ZONE)))
    k = hour - 1 + 24  # day 2
    assert tl.moves_hour_id[k] == hour
    assert tl.step_hour[k] == 24 + hour


def test_the_peak_hour_is_the_earliest_of_the_rounded_maximum():
    from fleetsim.aggregate.moves import peak_hours

    # MOVES' TVV-2: max(round(T, 2)) and the earliest hour of it. 95.004 and 95.001 round to
    # 95.00, a tie the earlier hour wins, though the later is hotter unrounded.
    day = np.full(24, 70.0)
    day[14], day[15] = 95.001, 95.004
    assert int(peak_hours(day[None])[0]) == 14
    day[15] = 95.006  # 95.01 after rounding: now the later hour is the peak
    assert int(peak_hours(day[None])[0]) == 15


@pytest.mark.parametrize("zone, pressure_inhg", [
    # MOVES5's default County table: Arizona's state record (countyID 4000, the county of state
    # zone 40000) and Washtenaw County, MI (26161, the pressure of the Washtenaw case).
    ('{ state = "AZ", month = 7 }', 27.6444),
    ('{ state = 26, month = 8 }', 29.1488),
    ('{ county = "26161", month = 8 }', 29.095),
])
def test_a_moves_zone_runs_at_its_countys_barometric_pressure(zone, pressure_inhg):
    """MOVES runs a zone at County.barometricPressure of its county (docs/conventions.md,
    Pressure); pressure_inhg or altitude given by the scenario wins."""
    s = parse_scenario(scenario_text(environment=f"moves_zone = {zone}"))
    assert s.environment.pressure_inhg == pressure_inhg
    given = parse_scenario(scenario_text(environment=f"moves_zone = {zone}\npressure_inhg = 28.0"))
    assert given.environment.pressure_inhg == 28.0
    low = parse_scenario(scenario_text(environment=f'moves_zone = {zone}\naltitude = "low"'))
    assert low.environment.pressure_inhg == 29.069
    assert parse_scenario(scenario_text()).environment.pressure_inhg == 29.069  # no zone


def test_every_bundled_zone_has_its_countys_pressure():
    zones = pd.read_csv(MOVES_DIR / "zonemonthhour.csv").zoneID.unique()
    counties = pd.read_csv(MOVES_DIR / "county.csv").set_index("countyID").barometricPressure
    assert all(z // 10 in counties.index for z in zones)
    assert counties.between(21.0, 31.0).all()
