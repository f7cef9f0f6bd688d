"""The run's clock: global hours, the tank temperature of each, park steps and drives.

Conventions (documented in docs/conventions.md): the clock starts at global hour 0 at the first
value of the ambient profile, which repeats every ``len(ambient_f)`` hours (24 values: one day;
24·n values: n distinct days, then again). Park step ``t`` (t = 1, 2, ...) is the change of tank
temperature from hour ``t − 1`` to hour ``t`` and belongs to day ``(t − 1) // 24`` (0-based; the
outputs count days from 1). A drive happens at the clock's current hour, purges at once, and then
lets ``hours`` pass with no park steps; the diurnal clock runs on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleetsim.physics import tank_temperature
from fleetsim.scenario import Scenario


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
    reference_drop_f: float  # ΔT_ref for backpurge [°F]
    step_hour: np.ndarray  # global hour t at the end of each park step
    step_day: np.ndarray  # 0-based day of each park step
    segments: tuple  # ("park", k0, k1) and Drive items in timeline order
    n_days: int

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
    n_clock = sum(e.hours for e in scenario.events)
    ambient = profile[np.arange(n_clock + 1) % len(profile)]
    if scenario.environment.tank_temperature == "moves-cold-soak":
        tank = tank_temperature.moves_cold_soak(ambient)
    else:
        tank = tank_temperature.ambient(ambient)
    ref = scenario.canister.backpurge_reference_drop_f
    if ref is None:
        first_day = tank[:24] if len(tank) >= 24 else tank
        ref = float(first_day.max() - first_day.min())
        if ref <= 0:
            ref = 1.0  # a flat profile never cools, so the reference never divides anything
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
    return Timeline(ambient_f=ambient, tank_f=tank, reference_drop_f=ref, step_hour=step_hour,
                    step_day=(step_hour - 1) // 24, segments=tuple(segments),
                    n_days=max(1, -(-n_clock // 24)))
