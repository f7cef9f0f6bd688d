"""Tiers 2–3: the two steppers agree, mass balances, identical vehicles scale, the III.d story."""

import platform
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleetsim import process
from fleetsim.activity import Trips, step_events
from fleetsim.engine import agents, vectorized
from fleetsim.engine.timeline import build_timeline
from fleetsim.fleet import build_fleet
from fleetsim.physics.vapor import tank_vapor_generated
from fleetsim.scenario import parse_scenario

from .conftest import park_drive_park, scenario_text


def _run(scenario, stepper):
    fleet = build_fleet(scenario)
    tl = build_timeline(scenario)
    return fleet, tl, stepper(fleet, tl, pressure_inhg=scenario.environment.pressure_inhg,
                              initial_load_g=scenario.canister.initial_load_g,
                              trace_vehicles=5)


def random_scenario(seed, n, days, bp, cold_soak, drives, rho, altitude, init):
    events = ""
    if drives:
        events = textwrap.dedent(f"""
            [[events]]
            type = "park"
            hours = {24 * days - 7}
            [[events]]
            type = "drive"
            purge_fraction = 0.6
            hours = 3
            [[events]]
            type = "park"
            hours = 30
            [[events]]
            type = "drive"
            purge_fraction = 0.2
            [[events]]
            type = "park"
            hours = 5
            """)
    group = textwrap.dedent(f"""
        [[groups]]
        name = "a"
        vehicles = {n}
        tank_gal = {{ dist = "normal", mean = 18.0, sd = 4.0, min = 6.0 }}
        fill_fraction = {{ dist = "uniform", low = 0.05, high = 0.95 }}
        canister_g = {{ dist = "lognormal", mean = 110.0, sd = 40.0, min = 10.0 }}
        capacity_fraction = {{ dist = "empirical", values = [0.3, 0.8, 1.2], weights = [1, 2, 1] }}
        rvp_psi = {{ dist = "empirical", values = [7.0, 9.0, 11.5] }}
        ethanol_pct = {{ dist = "empirical", values = [0.0, 10.0] }}
        backpurge_fraction = {{ dist = "uniform", low = 0.0, high = 0.6 }}
        tank_canister_correlation = {rho}

        [[groups]]
        name = "b"
        weight = 0.4
        vehicles = {max(1, n // 2)}
        tank_gal = 25.0
        canister_g = 150.0
        """)
    env = ('altitude = "high"\n' if altitude else "") + (
        "ambient_f = [" + ", ".join(f"{70 + 18 * np.sin(h / 24 * 6.283) + (h % 5):.3f}"
                                    for h in range(48)) + "]\n"
        + ('tank_temperature = "moves-cold-soak"' if cold_soak else ""))
    text = scenario_text(group, days=days, environment=env, events=events,
                         canister=f"backpurge_fraction = {bp}\ninitial_load_g = {init}")
    return parse_scenario(text.replace("seed = 7", f"seed = {seed}"))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31), st.integers(1, 25), st.integers(1, 4), st.floats(0.0, 0.9),
       st.booleans(), st.booleans(), st.floats(-0.9, 0.9), st.booleans(), st.floats(0, 40))
def test_agents_and_vectorized_agree_on_random_fleets(seed, n, days, bp, cold_soak, drives,
                                                      rho, altitude, init):
    s = random_scenario(seed, n, days, bp, cold_soak, drives, rho, altitude, init)
    _, _, a = _run(s, agents.run_chunk)
    _, _, v = _run(s, vectorized.run_chunk)
    for name in a.daily:
        np.testing.assert_allclose(v.daily[name], a.daily[name], rtol=1e-9, atol=1e-9,
                                   err_msg=name)
    for name in a.hourly:
        np.testing.assert_allclose(v.hourly[name], a.hourly[name], rtol=1e-9, atol=1e-12,
                                   err_msg=name)
    for name in a.traces:
        np.testing.assert_allclose(v.traces[name], a.traces[name], rtol=1e-9, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 60), st.integers(1, 6), st.floats(0.0, 1.0),
       st.booleans(), st.booleans(), st.floats(0, 40))
def test_mass_balance_on_random_fleets(seed, n, days, bp, cold_soak, drives, init):
    s = random_scenario(seed, n, days, bp, cold_soak, drives, 0.3, False, init)
    fleet, _, r = _run(s, vectorized.run_chunk)
    d = r.daily
    lhs = d["tvg_g"].sum(axis=0)
    rhs = (d["tvv_g"].sum(axis=0) + d["backpurge_g"].sum(axis=0)
           + d["drive_purge_g"].sum(axis=0) + d["load_end_g"][-1] - init)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-9 * max(1.0, lhs.max()))
    # bounds: load within 0..f·K, vented never negative
    assert np.all(d["load_end_g"] >= 0)
    assert np.all(d["load_end_g"] <= np.maximum(fleet.effective_capacity_g, init) + 1e-9)
    assert np.all(d["tvv_g"] >= 0)


def test_single_ideal_vehicle_tells_the_report_story():
    """III.d.ii day by day through the engine (K = 80 g, bp 35 %, E77 set-up)."""
    s = parse_scenario(scenario_text())
    _, _, r = _run(s, vectorized.run_chunk)
    g = tank_vapor_generated(10.0, 65.0, 105.0, headspace_gal=10.5)
    tvv = r.daily["tvv_g"][:, 0]
    load = r.daily["load_end_g"][:, 0]
    assert list(r.daily["tvg_g"][:, 0]) == pytest.approx([g, g, g])
    assert tvv[0] == 0.0 and load[0] == pytest.approx(0.65 * g)
    assert tvv[1] == pytest.approx(0.65 * g + g - 80.0) and load[1] == pytest.approx(52.0)
    assert tvv[2] == pytest.approx(52.0 + g - 80.0)
    assert r.daily["backpurge_g"][1, 0] == pytest.approx(0.35 * 80.0)  # from K, not from K + TVV


def test_n_identical_vehicles_give_n_times_one():
    one = parse_scenario(scenario_text())
    many = parse_scenario(scenario_text().replace("vehicles = 1", "vehicles = 37"))
    _, _, r1 = _run(one, vectorized.run_chunk)
    _, _, rn = _run(many, vectorized.run_chunk)
    for name in r1.daily:
        assert rn.daily[name].shape[1] == 37
        np.testing.assert_array_equal(rn.daily[name], np.repeat(r1.daily[name], 37, axis=1))
        assert rn.daily[name].sum() == pytest.approx(37 * r1.daily[name].sum(), rel=1e-12)
    # weighted means per vehicle are the single vehicle's
    np.testing.assert_allclose(rn.hourly_sum("tvv_g") / rn.weight_sum, r1.hourly_sum("tvv_g"),
                               rtol=1e-12)


def test_drive_purges_and_clock_runs_on():
    events = park_drive_park(24, 1.0, 24, drive_h=24)
    s = parse_scenario(scenario_text(events=events))
    _, tl, r = _run(s, vectorized.run_chunk)
    g = tank_vapor_generated(10.0, 65.0, 105.0, headspace_gal=10.5)
    assert tl.n_days == 3 and list(tl.step_day[24:26]) == [2, 2]  # day 2 is spent driving
    assert r.daily["drive_purge_g"][0, 0] == pytest.approx(0.65 * g)
    assert r.daily["load_end_g"][:, 0] == pytest.approx([0.0, 0.0, 0.65 * g])
    assert r.daily["tvg_g"][:, 0] == pytest.approx([g, 0.0, g])


def test_the_agents_loop_collects_young_objects_less_often_and_restores_the_collector(
        monkeypatch):
    """While the SimPy loop runs, the youngest generation's threshold is at least
    process.YOUNG_THRESHOLD; afterwards the process's own thresholds are back, results alike."""
    import gc

    seen, real = [], agents.VehicleAgent.park_hour

    def recording(self, k):
        seen.append(gc.get_threshold()[0])
        return real(self, k)

    before = gc.get_threshold()
    s = parse_scenario(scenario_text().replace("vehicles = 1", "vehicles = 4"))
    _, _, plain = _run(s, agents.run_chunk)
    monkeypatch.setattr(agents.VehicleAgent, "park_hour", recording)
    _, _, watched = _run(s, agents.run_chunk)
    assert seen and min(seen) >= process.YOUNG_THRESHOLD
    assert gc.get_threshold() == before
    for name in plain.daily:
        assert watched.daily[name].tobytes() == plain.daily[name].tobytes()


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's mallopt")
def test_the_kept_memory_settings_are_ones_glibc_accepts():
    """mallopt answers 0 for a value it refuses (an M_MMAP_THRESHOLD above 32 MB on 64-bit)."""
    assert process.MMAP_THRESHOLD_BYTES <= 32 * 1024 * 1024
    assert process.keep_freed_memory()


def test_only_the_command_keeps_freed_memory(monkeypatch):
    """console() (the fleetsim command, which owns its process) asks malloc to keep freed
    memory, before main() runs; main() called from Python does not."""
    from fleetsim import cli

    calls = []
    monkeypatch.setattr(process, "keep_freed_memory", lambda: calls.append("kept") or True)
    monkeypatch.setattr(cli, "one_thread_by_default", lambda: None)
    monkeypatch.setattr(cli, "_OWNS_PROCESS", False)
    bundled = Path(__file__).resolve().parent.parent / "scenarios" / "e77-nonideal.toml"
    assert cli.main(["validate", str(bundled)]) == 0 and calls == []
    monkeypatch.setattr(cli, "main", lambda: calls.append("main") or 0)
    with pytest.raises(SystemExit):
        cli.console()
    assert calls == ["kept", "main"]


def test_agents_clock_strikes_each_park_step_at_its_hour():
    """The agents' shared clock (agents.hour_clock) triggers step k's event when the
    simulation's time is the timeline's clock hour at the end of step k, a drive's hours
    passing between two steps, and every agent waiting on it resumes then."""
    import simpy

    tl = build_timeline(parse_scenario(scenario_text(events=park_drive_park(30, 0.5, 20,
                                                                            drive_h=3))))
    env = simpy.Environment()
    hours = agents.hour_clock(env, tl)
    struck, resumed = [], []
    for event in hours:
        event.callbacks.append(lambda e: struck.append((e.value, env.now)))

    def waiter(k):
        yield hours[k]
        resumed.append((k, env.now))

    for k in (0, 29, 30, tl.n_steps - 1):
        env.process(waiter(k))
    env.run()
    assert struck == [(k, int(h)) for k, h in enumerate(tl.step_hour)]
    assert tl.step_hour[30] - tl.step_hour[29] == 1 + 3  # the drive's hours in between
    assert resumed == [(k, int(tl.step_hour[k])) for k in (0, 29, 30, tl.n_steps - 1)]


def random_trips(rng, n, hours, most=5):
    """Up to ``most`` trips each of n vehicles in time order, none overlapping, some running
    past the end."""
    counts = rng.integers(0, most + 1, n)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    start, end = [], []
    for c in counts:
        gaps, lengths = rng.uniform(0, hours / max(c, 1), c), rng.uniform(0.05, 4.0, c)
        ends = np.cumsum(gaps + lengths)
        start.extend(ends - lengths)
        end.extend(ends)
    start, end = np.array(start, dtype=float), np.array(end, dtype=float)
    return Trips(offsets, start, end, 60.0 * (end - start))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31), st.integers(1, 40), st.integers(1, 4), st.floats(0.0, 0.9),
       st.booleans(), st.booleans(), st.booleans(), st.floats(0, 40))
def test_final_loads_are_the_loads_the_hour_by_hour_stepper_ends_with(
        seed, n, days, bp, cold_soak, leaks, everyone_parked, init):
    """The spin-up's loads alone (vectorized.final_loads) equal run_chunk's last loads bit for
    bit: fuels, backpurge fractions, leaks and per-vehicle trips all random."""
    s = random_scenario(seed, n, days, bp, cold_soak, False, 0.3, False, init)
    fleet, tl = build_fleet(s), build_timeline(s)
    rng = np.random.default_rng(seed)
    if leaks:
        fleet.leak_share = np.where(rng.random(len(fleet)) < 0.5, rng.uniform(0, 0.4), 0.0)
    trips = random_trips(rng, len(fleet), 24.0 * days, 0 if everyone_parked else 5)
    events = step_events(trips, tl.n_steps, tl.n_days, 20.0, fleet.weight)
    p = s.environment.pressure_inhg
    want = vectorized.run_chunk(fleet, tl, pressure_inhg=p, initial_load_g=init,
                                events=None if events.trivial else events)
    got = vectorized.final_loads(fleet, tl, pressure_inhg=p, initial_load_g=init,
                                 events=events)
    assert events.trivial or not everyone_parked
    assert np.array_equal(got, want.daily["load_end_g"][-1])
