"""The run's clock: global hours, the tank temperature of each, park steps and drives.

Conventions (documented in docs/conventions.md): the clock starts at global hour 0 at the first
value of the ambient profile, which repeats every ``len(ambient_f)`` hours (24 values: one day;
24·n values: n distinct days, then again). Park step ``t`` (t = 1, 2, ...) is the change of tank
temperature from hour ``t − 1`` to hour ``t`` and belongs to day ``(t − 1) // 24`` (0-based; the
outputs count days from 1). A drive happens at the clock's current hour, purges at once, and then
lets ``hours`` pass with no park steps; the diurnal clock runs on.

Backpurge (docs/model.md §3): a cooling step retains ``(1 − bp)^(drop / ΔT_ref)``, with ΔT_ref the
sum of its clock day's drops D_d (rule ``nightly``, computed on the whole day's profile whether
or not a vehicle is parked in it) or the scenario's fixed reference (rule ``drop``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fleetsim.config import Event, Scenario
from fleetsim.physics import canister, tank_temperature


@dataclass(frozen=True)
class Drive:
    step_index: int  # the drive happens after this many park steps
    hour: int  # global clock hour
    day: int  # 0-based
    purge_fraction: float
    hours: int


@dataclass(frozen=True)
class Timeline:
    ambient_f: np.ndarray  # [°F] at global hours 0..n_clock_hours
    tank_f: np.ndarray  # [°F] at global hours 0..n_clock_hours
    reference_drop_f: np.ndarray  # ΔT_ref of each park step's backpurge [°F]
    step_hour: np.ndarray  # global hour t at the end of each park step
    step_day: np.ndarray  # 0-based day of each park step
    segments: tuple  # ("park", k0, k1) and Drive items in timeline order
    n_days: int
    backpurge_rule: str = "nightly"
    day_drop_f: np.ndarray | None = None  # D_d of each clock day [°F] (nightly rule)
    ambient_days_f: np.ndarray | None = None  # [°F] at hours 0..24·(n_days + 1), whole days
    tank_days_f: np.ndarray | None = None  # [°F] likewise
    tank_model: str = "ambient"
    humidity_pct: np.ndarray | None = None  # relative humidity [%] at hours 0..n_clock (zones)

    @property
    def n_steps(self) -> int:
        return len(self.step_hour)

    @property
    def t_prev_f(self) -> np.ndarray:
        return self.tank_f[self.step_hour - 1]

    @property
    def t_now_f(self) -> np.ndarray:
        return self.tank_f[self.step_hour]

    @property
    def moves_hour_id(self) -> np.ndarray:
        """MOVES' hourID (1..24) of each park step (t − 1, t]: ``(t − 1) mod 24 + 1``, the hour
        from h − 1 to h o'clock of its day (docs/model.md §8, MOVES' clock)."""
        return ((self.step_hour - 1) % 24 + 1).astype(np.int32)

    @property
    def day_last_step(self) -> np.ndarray:
        """True at the last park step of each day."""
        nxt = np.append(self.step_day[1:], -1)
        return nxt != self.step_day

    @property
    def drives(self) -> list[Drive]:
        return [s for s in self.segments if isinstance(s, Drive)]


def build_timeline(scenario: Scenario) -> Timeline:
    """Lay the scenario's events on the global clock and compute tank temperatures."""
    profile = np.asarray(scenario.environment.ambient_f, dtype=float)
    n_clock, n_days = scenario.total_hours, scenario.n_days
    # The clock is laid over whole days, so the last day's D_d sees the day's whole profile;
    # the cold-soak model looks only backwards, so the extra hours change no earlier value.
    # One day more than the run: MOVES' per-day tank temperatures of the last day run on into
    # the next day's hourID 1 (aggregate/moves.day_profiles).
    ambient_days = profile[np.arange(24 * (n_days + 1) + 1) % len(profile)]
    if scenario.environment.tank_temperature == "moves-cold-soak":
        tank_days = tank_temperature.moves_cold_soak(ambient_days)
    else:
        tank_days = tank_temperature.ambient(ambient_days)
    ambient, tank = ambient_days[: n_clock + 1], tank_days[: n_clock + 1]
    rule = scenario.canister.backpurge_rule
    day_drop = canister.daily_drop_sums(tank_days[: 24 * n_days + 1])
    clock, k = 0, 0
    hours, segments = [], []
    for e in scenario.events:
        if e.type == "park":
            hours.extend(range(clock + 1, clock + e.hours + 1))
            segments.append(("park", k, k + e.hours))
            k += e.hours
        else:
            day = max(clock - 1, 0) // 24
            segments.append(Drive(k, clock, day, e.purge_fraction, e.hours))
        clock += e.hours
    step_hour = np.asarray(hours, dtype=np.int64)
    step_day = (step_hour - 1) // 24
    if rule == "drop":
        ref = np.full(len(step_hour), float(scenario.canister.backpurge_reference_drop_f))
    else:
        # A day that never cools has no cooling step to divide: any positive number will do.
        ref = np.where(day_drop[step_day] > 0, day_drop[step_day], 1.0)
    return Timeline(ambient_f=ambient, tank_f=tank, reference_drop_f=ref, step_hour=step_hour,
                    step_day=step_day, segments=tuple(segments), n_days=n_days,
                    backpurge_rule=rule, day_drop_f=day_drop, ambient_days_f=ambient_days,
                    tank_days_f=tank_days, tank_model=scenario.environment.tank_temperature,
                    humidity_pct=_repeat(scenario.environment.relative_humidity_pct, n_clock))


def spin_up_timeline(scenario: Scenario) -> Timeline | None:
    """The clock of ``[activity] spin_up_days`` (docs/model.md §8): that many whole days of one park
    on the first day's profile, ending where the run's clock starts (instant 0 of the run is
    the spin-up's last instant). None without a spin-up."""
    return _with_spin_up(scenario, run=False)


def soak_timeline(scenario: Scenario) -> Timeline | None:
    """The clock of the spin-up days and the run together, for the aggregate's soak paths
    (their soaks under way at the run's start began in the spin-up): 24·S steps of the first
    day's profile, then the run's events on its own profile. None without a spin-up."""
    return _with_spin_up(scenario, run=True)


def _with_spin_up(scenario: Scenario, *, run: bool) -> Timeline | None:
    activity = scenario.activity
    days = activity.spin_up_days if activity is not None else 0
    if not days:
        return None
    env = scenario.environment
    # The run's profile laid after the spin-up's days often enough to cover the run, so the
    # clock never wraps back into the spin-up's days.
    run_days = max(1, -(-sum(e.hours for e in scenario.events) // 24)) + 1
    reps = -(-24 * run_days // len(env.ambient_f)) if run else 0

    def laid(values):
        return tuple(values[:24]) * days + tuple(values) * reps if values is not None else None

    both = dataclasses.replace(env, ambient_f=laid(env.ambient_f),
                               relative_humidity_pct=laid(env.relative_humidity_pct))
    events = (Event("park", 24 * days), *(scenario.events if run else ()))
    return build_timeline(dataclasses.replace(scenario, environment=both, events=events))


def _repeat(profile, n_clock: int) -> np.ndarray | None:
    if profile is None:
        return None
    values = np.asarray(profile, dtype=float)
    return values[np.arange(n_clock + 1) % len(values)]
