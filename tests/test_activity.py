"""Per-vehicle activity (issue 10): every vehicle drives its own days.

The rule, as the issue states it: a trip occupies clock hours [a, b), a = 24·(day − 1) +
start_min/60, b = a + duration_min/60; a park step (t − 1, t] wholly inside [a, b] is skipped;
after the step whose interval holds b the load is multiplied by exp(−duration_min/τ), trips
ending in one step in order. The reference below writes that out independently of fleetsim.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fleetsim
from fleetsim.activity import (
    SOAK_WEIGHT_SCALE,
    Trips,
    moves_sample_trips,
    spin_up_and_run_trips,
    split_events,
    split_trips,
    step_events,
)
from fleetsim.cli import main
from fleetsim.moves.sample_days import soak_chain
from fleetsim.physics.vapor import tank_vapor_generated
from fleetsim.scenario import parse_scenario

from .conftest import scenario_text

HOT = [65.0 + 40.0 * (1 - math.cos(2 * math.pi * h / 24)) / 2 for h in range(24)]
TAU = 20.0


def reference(trips, *, days=2, headspace=10.5, capacity=45.0, bp=0.35):
    """Hour by hour, by the rule (and MODEL.md §3 with each day's own D_d)."""
    temps = np.array([HOT[h % 24] for h in range(24 * days + 1)])
    drops = np.maximum(0.0, temps[:-1] - temps[1:])
    d_day = drops.reshape(days, 24).sum(axis=1)
    load, daily_tvv, daily_purge = 0.0, np.zeros(days), np.zeros(days)
    load_end = np.zeros(days)
    spans = [(24 * (d - 1) + s / 60, 24 * (d - 1) + s / 60 + m / 60, m) for d, s, m in trips]
    for k in range(24 * days):
        t = k + 1
        d = k // 24
        driving = any(a <= t - 1 and t <= b for a, b, _ in spans)
        if not driving:
            if temps[t] > temps[t - 1]:
                g = tank_vapor_generated(10.0, temps[t - 1], temps[t], headspace_gal=headspace)
                total = load + g
                load = min(total, capacity)
                daily_tvv[d] += total - load
            elif temps[t] < temps[t - 1]:
                load = load - load * (1 - (1 - bp) ** (drops[k] / d_day[d]))
        for _a, b, minutes in spans:
            if t - 1 < b <= t or (b == 0 and t == 1):
                purged = load * (1.0 - math.exp(-minutes / TAU))
                load -= purged
                daily_purge[d] += purged
        load_end[d] = load
    return daily_tvv, daily_purge, load_end


def run_with_trips(tmp_path, trips, *, days=2, engine="vectorized", name="a", extra=""):
    (tmp_path / "car.csv").write_text("vehicle_id,headspace_gal,canister_g\ncar,10.5,45.0\n")
    rows = "".join(f"car,{d},{s},{m}\n" for d, s, m in trips)
    (tmp_path / "trips.csv").write_text("vehicle_id,day,start_min,duration_min\n" + rows)
    groups = '[[groups]]\nname = "g"\ntable = "car.csv"\n'
    text = scenario_text(groups, name=name, days=days, environment=f"ambient_f = {HOT}",
                         engine=engine)
    text += f'\n[activity]\ntrips = "trips.csv"\npurge_time_constant_min = {TAU}\n' + extra
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return fleetsim.run(fleetsim.load_scenario(path), tmp_path / f"out-{name}", figures=False)


@pytest.mark.parametrize("trips", [
    [(1, 600, 120)],                      # whole hours: 10:00-12:00, steps 10→11, 11→12 skipped
    [(1, 615, 30)],                       # within one hour: nothing skipped, purge after 10→11
    [(1, 1410, 90)],                      # 23:30 to 01:00: across midnight
    [(1, 605, 10), (1, 630, 20)],         # two trips ending in the same hour, in order
    [(1, 420, 45), (1, 1020, 75), (2, 480, 200)],
])
@pytest.mark.parametrize("engine", ["vectorized", "agents"])
def test_hand_computed_trips(tmp_path, trips, engine):
    r = run_with_trips(tmp_path, trips, engine=engine)
    tvv, purge, load_end = reference(trips)
    d = r.vehicle_daily
    np.testing.assert_allclose(d.tvv_g, tvv, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d.drive_purge_g, purge, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d.load_end_g, load_end, rtol=1e-12, atol=1e-12)
    assert d.trips.sum() == len(trips)
    assert d.drive_min.sum() == pytest.approx(sum(m for _, _, m in trips))


def test_whole_hour_trip_skips_its_steps(tmp_path):
    r = run_with_trips(tmp_path, [(1, 600, 120)])
    share = r.fleet_hourly.query("method == 'per-vehicle'").parked_share.to_numpy()
    assert list(np.flatnonzero(share < 1)) == [10, 11]  # steps ending at hours 11 and 12
    traces = r.traces
    assert (traces.tvg_g.to_numpy()[10:12] == 0).all()


def test_no_trips_is_exactly_the_parked_run(tmp_path):
    with_table = run_with_trips(tmp_path, [], name="empty")
    groups = '[[groups]]\nname = "g"\ntable = "car.csv"\n'
    path = tmp_path / "parked.toml"
    path.write_text(scenario_text(groups, name="parked", days=2, environment=f"ambient_f = {HOT}"))
    parked = fleetsim.run(fleetsim.load_scenario(path), tmp_path / "p", figures=False)
    cols = ["tvg_g", "tvv_g", "backpurge_g", "drive_purge_g", "load_end_g"]
    pd.testing.assert_frame_equal(with_table.vehicle_daily[cols], parked.vehicle_daily[cols])
    pd.testing.assert_frame_equal(with_table.comparison.drop(columns="drove_share"),
                                  parked.comparison.drop(columns="drove_share"))


def test_a_zero_minute_trip_changes_nothing(tmp_path):
    base = run_with_trips(tmp_path, [(1, 900, 30)], name="one")
    more = run_with_trips(tmp_path, [(1, 300, 0), (1, 900, 30), (2, 61, 0)], name="zeros")
    cols = ["tvg_g", "tvv_g", "backpurge_g", "drive_purge_g", "load_end_g"]
    pd.testing.assert_frame_equal(base.vehicle_daily[cols], more.vehicle_daily[cols])


def test_full_purge_trip_agrees_with_the_aggregate_of_one_vehicle(tmp_path):
    """One ideal vehicle whose trip empties the canister: the aggregate's soak after the trip
    starts from X = 0, so both methods vent the same every hour."""
    (tmp_path / "car.csv").write_text("vehicle_id,headspace_gal,canister_g\ncar,10.5,45.0\n")
    (tmp_path / "trips.csv").write_text("vehicle_id,day,start_min,duration_min\ncar,2,300,60\n")
    groups = '[[groups]]\nname = "g"\ntable = "car.csv"\n'
    text = scenario_text(groups, name="full", days=3, environment=f"ambient_f = {HOT}")
    text += '\n[activity]\ntrips = "trips.csv"\npurge_time_constant_min = 1e-3\n'
    path = tmp_path / "full.toml"
    path.write_text(text)
    h = fleetsim.run(fleetsim.load_scenario(path), tmp_path / "o", figures=False).fleet_hourly
    pv = h[h.method == "per-vehicle"].tvv_g.to_numpy()
    agg = h[h.method == "aggregate"].tvv_g.to_numpy()
    assert pv.sum() > 5
    np.testing.assert_allclose(agg, pv, atol=1e-9)


# ------------------------------------------------------------------------------------------------


def sampled_text(n=600, days=3, name="s", extra="") -> str:
    """A group of cars on MOVES' sample days from a Friday; ``extra`` goes into [activity]."""
    groups = textwrap.dedent(f"""
        [[groups]]
        name = "g"
        vehicles = {n}
        tank_gal = 19.1
        canister_g = {{ dist = "uniform", low = 40.0, high = 140.0 }}
        capacity_fraction = {{ dist = "uniform", low = 0.4, high = 1.1 }}
        """)
    text = scenario_text(groups, name=name, days=days,
                         fuel="rvp_psi = 9.0\nethanol_pct = 10.0")
    return text + '\n[activity]\nsource = "moves-sample"\nfirst_day = "friday"\n' + extra


def sampled(tmp_path, n=600, days=3, name="s", extra="", chunk=None, engine=None):
    return fleetsim.run(parse_scenario(sampled_text(n, days, name, extra)),
                        tmp_path / f"{name}-{chunk}-{engine}", figures=False, chunk_size=chunk,
                        engine=engine)


def test_moves_sample_is_chunk_and_engine_invariant(tmp_path):
    whole = sampled(tmp_path, n=9000, chunk=250_000)
    pieces = sampled(tmp_path, n=9000, chunk=4096)
    for table in ("vehicle_daily.parquet", "fleet_hourly.parquet", "comparison.parquet"):
        assert (whole.path / table).read_bytes() == (pieces.path / table).read_bytes(), table
    agents = sampled(tmp_path, n=150, engine="agents", name="ag")
    vector = sampled(tmp_path, n=150, engine="vectorized", name="ag")
    cols = ["tvg_g", "tvv_g", "backpurge_g", "drive_purge_g", "load_end_g", "trips"]
    pd.testing.assert_frame_equal(agents.vehicle_daily[cols], vector.vehicle_daily[cols])


def test_mass_balance_with_activity(tmp_path):
    r = sampled(tmp_path)
    d = r.vehicle_daily
    by = d.groupby("vehicle_id")
    last = d.loc[by["day"].idxmax()].set_index("vehicle_id")
    start = r.vehicles.set_index("vehicle_id").initial_load_g
    assert (start > 0).mean() > 0.5  # the spin-up days loaded the canisters
    rhs = by.tvv_g.sum() + by.backpurge_g.sum() + by.drive_purge_g.sum() + last.load_end_g
    np.testing.assert_allclose(by.tvg_g.sum() + start, rhs, rtol=1e-10)
    assert d.drive_purge_g.sum() > 0 and d.trips.sum() > 0


#: One vehicle's trips as (start hour, minutes); starts on whole or half hours and durations of
#: 0, 30 or whole hours hit the edges of the rule (a trip ending on a step's boundary, whole
#: steps skipped, a trip running past the run's end).
_vehicle_trips = st.lists(st.tuples(st.integers(0, 2 * 23), st.sampled_from([0, 15, 30, 60,
                                                                             120, 200])),
                          max_size=5)


@settings(max_examples=60, deadline=None)
@given(st.lists(_vehicle_trips, min_size=1, max_size=6),
       st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6))
def test_layout_matches_a_step_by_step_count(vehicles, weights):
    """step_events against the rule written out step by step: skipped steps, purge steps,
    trips and minutes started per day, and the soak table (the weight parked in step k whose
    soak began at k0, the step after its latest purge)."""
    n_steps, n_days = 24, 1
    starts, durations, offsets = [], [], [0]
    for trips in vehicles:
        t = 0.0
        for half_hours, minutes in trips:  # laid one after another: no overlap
            t += half_hours / 2
            starts.append(t)
            durations.append(float(minutes))
            t += minutes / 60
        offsets.append(len(starts))
    a, m = np.array(starts), np.array(durations)
    trips = Trips(np.array(offsets, dtype=np.int64), a, a + m / 60, m)
    weight = np.array(weights[: len(vehicles)]) / max(sum(weights[: len(vehicles)]), 1.0)
    ev = step_events(trips, n_steps, n_days, TAU, weight)

    table = np.zeros((n_steps, n_steps), dtype=object)
    purges = [[] for _ in range(n_steps)]
    for v in range(len(vehicles)):
        mine = range(offsets[v], offsets[v + 1])
        skipped = {s for j in mine for s in range(n_steps)
                   if starts[j] <= s and s + 1 <= starts[j] + durations[j] / 60}
        purge = [math.ceil(starts[j] + durations[j] / 60) - 1 for j in mine]
        for j, p in zip(mine, purge):
            if 0 <= p < n_steps:
                purges[p].append((v, math.exp(-durations[j] / TAU)))
        w_q = int(round(weight[v] * SOAK_WEIGHT_SCALE))
        for k in range(n_steps):
            assert ev.parked[k, v] == (k not in skipped)
            if k not in skipped:
                table[k, max([p + 1 for p in purge if 0 <= p < k], default=0)] += w_q
        assert ev.trips_started[0, v] == len(mine)
        assert ev.drive_min[0, v] == pytest.approx(sum(durations[j] for j in mine))
    assert (ev.soak_table == table.astype(float)).all()  # exact: integers below 2^53
    got = [list(zip(ev.purge_vehicle[ev.purge_offsets[k]:ev.purge_offsets[k + 1]],
                    ev.purge_retained[ev.purge_offsets[k]:ev.purge_offsets[k + 1]]))
           for k in range(n_steps)]
    assert got == [[(v, pytest.approx(r)) for v, r in p] for p in purges]


@given(st.one_of(st.floats(0.0, 1e6), st.integers(0, 10_000).map(lambda d: 24.0 * d),
                 st.integers(1, 10_000).map(lambda d: math.nextafter(24.0 * d, 0.0))))
def test_day_of_is_floor_division(hour):
    from fleetsim.activity import _day_of

    assert _day_of(hour) == int(hour // 24.0)


#: MOVES' weekday soak shares (shared/moves/README.md, "The soak chain"; MODEL.md §8): the
#: share parked on a day, and the shares parked exactly 1, 2, 3, 4 and 5+ days (E).
WEEKDAY_F1 = 0.126675
WEEKDAY_E = (0.017735, 0.014162, 0.008530, 0.006037, 0.080211)


def _weekend_e():
    """The weekend's E written out from its F values (dayID 2: F1 = 0.126801152, F2…F5 as on
    weekdays): G(k) = F1·…·Fk, E_k = G(k) − G(k+1), E_5+ = G(5)."""
    f = [0.126801152, 0.86, 0.87, 0.91, 0.93]
    g = np.cumprod(f)
    return f[0], (g[0] - g[1], g[1] - g[2], g[2] - g[3], g[3] - g[4], g[4])


def _parked_days(started: np.ndarray) -> np.ndarray:
    """(days, vehicles): whole days parked so far today (0 if it drove), 5 for 5 or more; a
    car parked since the run's start counts from day 1 (its earlier days are unknown)."""
    out = np.zeros(started.shape, dtype=int)
    for d in range(started.shape[0]):
        prev = out[d - 1] if d else np.zeros(started.shape[1], dtype=int)
        out[d] = np.where(started[d], 0, np.minimum(prev + 1, 5))
    return out


def test_the_soak_chain_keeps_moves_shares_on_every_day():
    """Issue 20: the share not started is F1 on every day (it grew 12.7, 22, 29, 35, 39 %), and
    on days where the history is known the shares parked exactly 1…4 days are MOVES' E."""
    n, days = 200_000, 12
    _, trips = moves_sample_trips(5, 0, 0, n, days, "monday")
    started = step_events(trips, 24 * days, days, TAU).trips_started > 0
    parked = _parked_days(started)
    we_f1, we_e = _weekend_e()
    for d in range(days):
        weekend = d % 7 in (5, 6)
        f1, e = (we_f1, we_e) if weekend else (WEEKDAY_F1, WEEKDAY_E)
        share = (~started[d]).mean()
        assert abs(share - f1) < 4.5 * math.sqrt(f1 * (1 - f1) / n), (d, share)
        if d >= 5:  # five days of history: parked exactly k days is visible for k <= 4
            for k in range(1, 5):
                got = (parked[d] == k).mean()
                assert abs(got - e[k - 1]) < 4.5 * math.sqrt(e[k - 1] / n) + 2e-4, (d, k, got)


def test_the_chain_is_moves_own_numbers():
    chain = soak_chain(5)
    np.testing.assert_allclose(chain.e, WEEKDAY_E, atol=2e-6)
    assert chain.q == pytest.approx(0.017735 / (1 - 0.126675), rel=1e-4)  # 0.0203, not F1
    np.testing.assert_allclose(chain.stay[:3], (0.7985, 0.6023, 0.7077), atol=1e-4)
    assert chain.stay[3:] == (0.93, 0.93)
    _, started_per_day = moves_sample_trips(3, 0, 0, 50_000, 3, "monday")
    per_started = started_per_day.offsets[-1] / (
        step_events(started_per_day, 72, 3, TAU).trips_started > 0).sum()
    assert 5.0 < per_started < 6.5  # a started day takes a started sample day


def test_spin_up_days_make_day_one_stationary():
    """With a week of spin-up days the history of day 1 is known: the shares parked exactly
    1…4 days are MOVES' E from day 1 on (shared/moves/README.md's numbers, written out), and
    the chain carries on from the spin-up into the run."""
    n, spin, days = 200_000, 7, 3  # spin-up Tue … Mon, run Tue … Thu: weekdays at day 1
    before, trips = moves_sample_trips(5, 0, 0, n, days, "tuesday", spin)
    assert before.start_h.max() < 24 * spin and trips.start_h.min() >= 0
    started = np.concatenate([step_events(before, 24 * spin, spin, TAU).trips_started > 0,
                              step_events(trips, 24 * days, days, TAU).trips_started > 0])
    parked = _parked_days(started)
    for d in range(spin, spin + days):
        assert abs((~started[d]).mean() - WEEKDAY_F1) < 4.5 * math.sqrt(
            WEEKDAY_F1 * (1 - WEEKDAY_F1) / n)
        for k in range(1, 5):
            got = (parked[d] == k).mean()
            e = WEEKDAY_E[k - 1]
            assert abs(got - e) < 4.5 * math.sqrt(e / n) + 2e-4, (d, k, got)


def test_spin_up_loads_the_canisters_of_cars_parked_for_days(tmp_path):
    """A car parked on day 1 arrives with the load of the days it was parked (spin-up): with
    spin_up_days = 0 every car starts from canister.initial_load_g (0 here)."""
    warm = sampled(tmp_path, n=2000, days=1, name="warm")
    cold = sampled(tmp_path, n=2000, days=1, name="cold", extra="spin_up_days = 0\n")
    assert (cold.vehicles.initial_load_g == 0).all()
    v = warm.vehicles.set_index("vehicle_id")
    day1 = warm.vehicle_daily.set_index("vehicle_id")
    parked = day1.trips == 0  # not started on day 1: parked since before it
    assert parked.mean() == pytest.approx(0.127, abs=0.03)
    assert (v.initial_load_g[parked] > 0).mean() > 0.95
    assert warm.manifest["soak_spin_up_days"] == 7 and cold.manifest["soak_spin_up_days"] == 0
    # Loaded canisters break through sooner: day 1 vents more than from empty canisters, and
    # the aggregate's soaks under way at day 1 began in the spin-up too.
    assert warm.vehicle_daily.tvv_g.sum() > cold.vehicle_daily.tvv_g.sum()
    assert warm.comparison.aggregate_tvv_g.iloc[0] > 2 * cold.comparison.aggregate_tvv_g.iloc[0]


@pytest.mark.parametrize("rows, message", [
    ("car,1,600,60\ncar,1,630,10\n", "row 3 column start_min: overlaps"),
    ("bus,1,600,60\n", "row 2 column vehicle_id: not a vehicle of the fleet"),
    ("car,1,600,-5\n", "row 2 column duration_min: must be >= 0"),
    ("car,3,600,60\n", "row 2 column day: must be a whole day of the run"),
    ("car,2,1400,120\n", "row 2 column duration_min: the trip ends after the run"),
])
def test_bad_trip_tables(tmp_path, capsys, rows, message):
    (tmp_path / "car.csv").write_text("vehicle_id,headspace_gal,canister_g\ncar,10.5,45.0\n")
    (tmp_path / "trips.csv").write_text("vehicle_id,day,start_min,duration_min\n" + rows)
    groups = '[[groups]]\nname = "g"\ntable = "car.csv"\n'
    text = scenario_text(groups, name="bad", days=2) + '\n[activity]\ntrips = "trips.csv"\n'
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fleetsim: error: activity.trips: trips.csv: ") and message in err, err
    assert len(err.splitlines()) == 1


def test_activity_and_fleet_events_together_is_an_error(tmp_path):
    from fleetsim.errors import FleetsimInputError

    events = '\n[[events]]\ntype = "park"\nhours = 24\n'
    text = scenario_text(events=events) + '\n[activity]\nsource = "moves-sample"\n'
    with pytest.raises(FleetsimInputError, match="^activity: "):
        parse_scenario(text)


def test_activity_is_recorded(tmp_path):
    r = sampled(tmp_path, n=50)
    assert set(r.vehicles.activity) == {"moves-sample (first day friday)"}
    assert r.manifest["purge_time_constant_min"] == 20.0
    assert r.comparison.drove_share.between(0, 1).all()


@pytest.mark.parametrize("spin, days", [(7, 5), (2, 1)])
def test_events_of_spin_up_and_run_laid_once_are_each_part_laid_alone(spin, days):
    """The run lays MOVES sample days of spin-up and run on one clock and cuts them at day 1
    (split_events); laying the spin-up's trips and the run's trips each on its own clock
    (split_trips, then step_events twice) gives the same arrays, exactly. The run keeps the
    soak-start table of the joined clock, whose spin-up corner is the spin-up's own table."""
    n = 3000
    weight = np.random.default_rng(1).random(n) / n
    trips = spin_up_and_run_trips(11, 0, 0, n, days, "friday", spin)
    first, then = split_events(step_events(trips, 24 * (spin + days), spin + days, TAU, weight),
                               24 * spin, spin)
    before, after = split_trips(trips, 24.0 * spin)
    assert before.end_h.max() <= 24.0 * spin  # the trips under way at midnight end there
    alone = (step_events(before, 24 * spin, spin, TAU, weight),
             step_events(after, 24 * days, days, TAU, weight))
    for cut, own in zip((first, then), alone):
        for name in ("parked", "purge_offsets", "purge_vehicle", "purge_retained",
                     "trips_started", "drive_min", "drove_weight"):
            np.testing.assert_array_equal(getattr(cut, name), getattr(own, name), err_msg=name)
        assert cut.soak_total == own.soak_total
    np.testing.assert_array_equal(first.soak_table, alone[0].soak_table)
    # The run's own table, soaks since its start, is the joined one's with every soak begun
    # before day 1 taken as begun at it.
    joined = then.soak_table
    np.testing.assert_array_equal(
        np.column_stack([joined[:, :24 * spin + 1].sum(axis=1), joined[:, 24 * spin + 1:]]),
        alone[1].soak_table)


@settings(max_examples=300, deadline=None)
@given(duration_min=st.integers(0, 3000).map(float) | st.floats(0.0, 3000.0),
       tau_min=st.floats(0.5, 200.0))
def test_the_tabled_retention_is_the_exponential_of_the_same_argument(duration_min, tau_min):
    """The layout's table of whole minutes gives exp(−d/τ) itself (the same double), and a
    duration it does not hold (a fraction of a minute, or past a day) the exponential."""
    from fleetsim.physics.trips import TABLE_MINUTES, retention_table, tabled_retention

    table = retention_table(tau_min, TABLE_MINUTES)
    assert tabled_retention(duration_min, tau_min, table) == math.exp(-duration_min / tau_min)


def _sampled_scenario(n, days=2, extra=""):
    return parse_scenario(sampled_text(n, days, extra=extra))


@pytest.mark.parametrize("engine", ["vectorized", "agents"])
def test_a_built_chunk_carries_its_day_one_loads_and_drops_the_spin_up(engine):
    """Issue 35 item 3: the spin-up days are stepped as the chunk is built and their trips
    dropped; the loads at day 1 are those of stepping the spin-up hour by hour with every
    record (run_chunk on the spin-up's clock and events, its last day's load_end_g), to 1e-12,
    and the run's events no longer share memory with the spin-up's."""
    from fleetsim.activity import chunk_events
    from fleetsim.engine import vectorized
    from fleetsim.engine.chunks import build_chunk
    from fleetsim.engine.timeline import spin_up_timeline
    from fleetsim.runner import preflight

    scenario = _sampled_scenario(700)
    plan, timeline = preflight(scenario)
    chunk, events = build_chunk(plan, timeline, 0, 0, 700, engine)
    assert events.spin_up is None
    again = plan.build(0, 0, 700)
    full = chunk_events(scenario, plan.trip_table, again, timeline)
    stepped = vectorized.run_chunk(again, spin_up_timeline(scenario),
                                   pressure_inhg=scenario.environment.pressure_inhg,
                                   initial_load_g=0.0, events=full.spin_up, trace_vehicles=0)
    want = stepped.daily["load_end_g"][-1]
    assert (want > 0).mean() > 0.5  # the spin-up loaded most canisters
    np.testing.assert_allclose(chunk.initial_load_g, want, rtol=1e-12, atol=1e-12)
    for name in ("parked", "purge_vehicle", "purge_retained", "soak_table"):
        assert np.array_equal(getattr(events, name), getattr(full, name)), name
        assert not np.shares_memory(getattr(full, name), getattr(full.spin_up, name)), name


def test_activity_runs_take_smaller_chunks_by_default():
    """[output] chunk_size unset: 250,000 vehicles a chunk, 81,920 with [activity] (a chunk
    holds all its trips; benchmarks/README.md); a chunk_size given is kept."""
    from fleetsim.config import ACTIVITY_CHUNK_SIZE, CHUNK_SIZE
    from fleetsim.runner import check_run_options

    assert (CHUNK_SIZE, ACTIVITY_CHUNK_SIZE) == (250_000, 81_920)
    plain = parse_scenario(scenario_text())
    assert plain.chunk_size == 250_000
    assert check_run_options(plain, None, None, None, None)[1] == 253_952  # 62 blocks of 4096
    active = _sampled_scenario(10)
    assert active.chunk_size == 81_920
    assert check_run_options(active, None, None, None, None)[1] == 81_920
    given_size = _sampled_scenario(10, extra="\n[output]\nchunk_size = 300000\n")
    assert given_size.chunk_size == 300_000
