"""The ``agents`` stepper: one SimPy process per vehicle, the readable reference.

Each :class:`VehicleAgent` owns its tank, canister and capacity fraction and walks the timeline
hour by hour, calling the same physics functions as the vectorized stepper on its own scalars.
The hours are struck by one clock process (:func:`hour_clock`): each park step is one SimPy event
that every parked agent waits for, as the diurnal temperature step is one for the whole fleet.
A vehicle's own trips (per-vehicle activity) are its own timeouts. Results go straight into the
chunk's preallocated arrays (no per-step objects are collected).
"""

from __future__ import annotations

from array import array

import numpy as np
import simpy

from fleetsim import process
from fleetsim.activity import StepEvents
from fleetsim.engine import kernels
from fleetsim.engine.results import (
    HOURLY_FIELDS,
    ChunkResult,
    block_sums,
    forward_fill_days,
    trace_count,
)
from fleetsim.engine.timeline import Drive, Timeline
from fleetsim.engine.vectorized import HourCallback, distinct_rows, unit_tvg_by_fuel
from fleetsim.fleet import FleetChunk
from fleetsim.physics import canister

#: Daily fields an agent adds up hour by hour (load_end_g is set, not summed).
SUMMED_DAILY = ("tvg_g", "tvv_g", "backpurge_g", "drive_purge_g")

class Hours:
    """What every agent of a chunk shares about each park step, computed once with the same
    physics functions the vectorized stepper calls (so both see the same numbers): the
    per-gallon TVG of each distinct fuel, the backpurge retention of each distinct fraction,
    the step's day, and whether it warms (1), cools (−1) or is flat (0); and each vehicle's own
    headspace, f·K and leak share, read out of the chunk once (f·K is computed each time the
    chunk is asked for it). Python floats and lists, because an agent reads them one at a
    time."""

    def __init__(self, chunk: FleetChunk, timeline: Timeline, pressure_inhg: float):
        self.timeline = timeline
        per_gal, self.fuel_index = unit_tvg_by_fuel(chunk, timeline, pressure_inhg)
        self.per_gal_by_step = np.ascontiguousarray(per_gal.T)  # (step, fuel)
        per_gal = self.per_gal_by_step.tolist()  # [step][fuel], for one agent at a time
        bp_values, self.bp_index = distinct_rows(chunk.backpurge_fraction)
        drop = np.maximum(0.0, timeline.t_prev_f - timeline.t_now_f)
        retained = [canister.backpurge_factor(bp_values[:, 0], drop[k],
                                              timeline.reference_drop_f[k]).tolist()
                    for k in range(timeline.n_steps)]  # [step][backpurge fraction]
        kind = np.sign(timeline.t_now_f - timeline.t_prev_f).astype(int).tolist()
        self.day_end = timeline.day_last_step.tolist()
        # All of a step's terms in one tuple: (kind, day, last step of its day, per-gallon TVG
        # by fuel, retained share by backpurge fraction); an agent's hour unpacks one entry.
        self.steps = list(zip(kind, timeline.step_day.tolist(), self.day_end, per_gal,
                              retained))
        self.headspace_gal, self.effective_capacity_g, self.leak_share = (
            np.asarray(v, dtype=float).tolist()
            for v in (chunk.headspace_gal, chunk.effective_capacity_g, chunk.leaks))
        # Zeros to copy (a slice of an array is a memcpy) for each agent's own records.
        self.zero_steps = array("d", bytes(8 * timeline.n_steps))
        self.zero_days = array("d", bytes(8 * timeline.n_days))


class VehicleAgent:
    """One parked vehicle: its tank, its canister, its state."""

    def __init__(self, i: int, hours: Hours, res: ChunkResult, initial_load_g: float,
                 events: StepEvents | None = None, purges: dict | None = None):
        """Vehicle ``i`` of the chunk whose shared terms are ``hours``, recording into
        ``res``."""
        self.i, self.timeline, self.res = i, hours.timeline, res
        self.hours = hours
        timeline = hours.timeline
        # Its own records, doubles in place (array "d", zeros to start), not lists of float
        # objects: lists of floats keep every float alive as an object of its own.
        self.hourly = {f: hours.zero_steps[:] for f in HOURLY_FIELDS}
        self.daily = {f: hours.zero_days[:] for f in SUMMED_DAILY}
        self.hour_tvg, self.hour_tvv, self.hour_backpurge, self.hour_load = (
            self.hourly[f] for f in ("tvg_g", "tvv_g", "backpurge_g", "load_g"))
        self.day_tvg, self.day_tvv, self.day_backpurge = (
            self.daily[f] for f in ("tvg_g", "tvv_g", "backpurge_g"))
        self.fuel = int(self.hours.fuel_index[i])
        self.bp = int(self.hours.bp_index[i])
        # This vehicle's own trips: the steps it drives through and its purges by step.
        self.parked = events.parked[:, i] if events is not None else None
        self.purges = purges or {}
        # Its own tank, canister and leak; its fuel and backpurge fraction are in `hours`.
        self.headspace_gal = hours.headspace_gal[i]
        self.effective_capacity_g = hours.effective_capacity_g[i]
        self.leak_share = hours.leak_share[i]
        self.load_g = initial_load_g
        self.traced = i < res.traces["load_g"].shape[0]
        self.written = np.zeros(timeline.n_days, dtype=bool)

    def park_hour(self, k: int) -> None:
        kind, d, day_end, per_gal, retained = self.hours.steps[k]
        # Only what the hour changes is recorded: the agent's records start at 0.0, and a sum
        # that starts at 0.0 is unchanged by adding 0.0, so a quiet field is left as it is.
        if kind > 0:
            # Wade–Reddy (vapor.tank_vapor_generated) per gallon for this fuel, times S.
            tvg = self.headspace_gal * per_gal[self.fuel]
            # The one canister rule, as the fleet kernels call it (a leak's share goes direct).
            self.load_g, tvv = canister.warmed(self.load_g, tvg, self.leak_share * tvg,
                                               self.effective_capacity_g)
            # Recorded in the agent's own arrays (cheap per hour; bound once in __init__, the
            # same arrays as self.hourly and self.daily); run_chunk gathers them.
            self.day_tvg[d] += tvg  # (activity runs redo tvg_g at the end)
            self.day_tvv[d] += tvv
            self.hour_tvg[k] = tvg
            self.hour_tvv[k] = tvv
            if self.traced:
                traces = self.res.traces
                traces["tvg_g"][self.i, k] = tvg
                traces["tvv_g"][self.i, k] = tvv
        elif kind < 0:
            self.load_g, purged = canister.drawn_off(self.load_g, 1.0 - retained[self.bp])
            self.day_backpurge[d] += purged
            self.hour_backpurge[k] = purged
        self.hour_load[k] = self.load_g
        if self.traced:
            self.res.traces["load_g"][self.i, k] = self.load_g
        if day_end:
            self.end_of_day(d)

    def trip_ends(self, k: int) -> None:
        """The drive purges of this vehicle's trips ending in step k, in order."""
        d = self.timeline.step_day[k]
        for retained in self.purges.get(k, ()):
            self.load_g, purged = canister.drawn_off(self.load_g, 1.0 - retained)
            self.daily["drive_purge_g"][d] += purged
        self.hourly["load_g"][k] = self.load_g
        if self.traced:
            self.res.traces["load_g"][self.i, k] = self.load_g
        if self.hours.day_end[k]:
            self.end_of_day(d)

    def drive_through(self, k: int) -> None:
        """A step the vehicle spends driving: nothing happens to its canister."""
        self.hourly["load_g"][k] = self.load_g
        if self.traced:
            self.res.traces["load_g"][self.i, k] = self.load_g

    def drive(self, event: Drive) -> None:
        self.load_g, purged = canister.drawn_off(self.load_g, event.purge_fraction)
        self.daily["drive_purge_g"][event.day] += purged
        self.end_of_day(event.day)

    def end_of_day(self, d: int) -> None:
        self.res.daily["load_end_g"][d, self.i] = self.load_g
        self.written[d] = True

    def run(self, env: simpy.Environment, strikes: list[simpy.Event]):
        """The vehicle's life: each park step ``k`` when the clock strikes ``strikes[k]``
        (:func:`hour_clock`); the fleet's drives (fleet-level events) as they come, between its
        park steps."""
        if self.parked is not None:
            yield from self.run_own_days(env, strikes)
            return
        park_hour = self.park_hour  # bound once: called every hour
        for segment in self.timeline.segments:
            if isinstance(segment, Drive):
                self.drive(segment)  # the clock lets the drive's hours pass before the next step
            else:
                for k in range(segment[1], segment[2]):
                    yield strikes[k]
                    park_hour(k)

    def run_own_days(self, env: simpy.Environment, strikes: list[simpy.Event]):
        """Its own days: each step it is parked when the clock strikes it, a timeout of its own
        for each stretch of steps it drives through, and the drive purge at the step where each
        trip ends."""
        n_steps, k = self.timeline.n_steps, 0
        while k < n_steps:
            if self.parked[k]:
                yield strikes[k]
                self.park_hour(k)
                self.trip_ends(k)
                k += 1
                continue
            stop = k
            while stop < n_steps and not self.parked[stop]:
                stop += 1
            # Driving: no TVG, no vent, no backpurge. The timeout ends when the clock strikes
            # step stop - 1, and the clock's next strike (step stop) is still to come.
            yield env.timeout(stop - k)
            for j in range(k, stop):
                self.drive_through(j)
                self.trip_ends(j)
            k = stop


def hour_clock(env: simpy.Environment, timeline: Timeline, on_step=None) -> list[simpy.Event]:
    """One event per park step, each triggered by a clock process at the step's end (a fleet
    drive's hours pass between two steps), for every agent to wait on.

    The agents share the hour as they share its temperatures: one event per hour for the
    fleet, where one timeout per agent per hour would make SimPy schedule, order and pop an
    event per agent per hour, costing more than the agents' own work. Each agent still computes
    its own hour, in the same order, so the numbers are the same. ``on_step()``, if given, is
    called as each step is struck (a progress bar).
    """
    strikes = [env.event() for _ in range(timeline.n_steps)]

    def clock():
        for segment in timeline.segments:
            if isinstance(segment, Drive):
                if segment.hours:
                    yield env.timeout(segment.hours)
            else:
                for k in range(segment[1], segment[2]):
                    yield env.timeout(1)
                    strikes[k].succeed(k)
                    if on_step is not None:
                        on_step()

    env.process(clock())
    return strikes


def run_chunk(chunk: FleetChunk, timeline: Timeline, *, pressure_inhg: float,
              initial_load_g: float | np.ndarray, trace_vehicles: int = 0,
              on_hour: HourCallback | None = None,
              events: StepEvents | None = None, on_step=None) -> ChunkResult:
    """Simulate one chunk with one SimPy process per vehicle; same contract as vectorized,
    and ``on_step(n)`` called with the chunk's n vehicles as each park step is struck."""
    n, n_steps = len(chunk), timeline.n_steps
    res = ChunkResult.empty(timeline.n_days, n, n_steps,
                            trace_count(chunk.start, n, trace_vehicles), chunk.weight)
    env = simpy.Environment()
    purges = events.purges_by_vehicle() if events is not None else [None] * n
    hours = Hours(chunk, timeline, pressure_inhg)
    initial = np.broadcast_to(np.asarray(initial_load_g, dtype=float), (n,))
    agents = [VehicleAgent(i, hours, res, float(initial[i]), events, purges[i])
              for i in range(n)]
    strikes = hour_clock(env, timeline, None if on_step is None else lambda: on_step(n))
    for agent in agents:
        env.process(agent.run(env, strikes))
    with process.fewer_young_collections():  # speed only: see fleetsim.process
        env.run()
    # The agents' own records as arrays; fleet sums are reduced from them like the vectorized
    # stepper's (agents run small fleets, so an hours x vehicles array is cheap).
    hourly = {f: np.frombuffer(b"".join(a.hourly[f] for a in agents)).reshape(n, n_steps)
              .T.copy() for f in HOURLY_FIELDS}
    for f in SUMMED_DAILY:
        res.daily[f][:] = np.frombuffer(b"".join(a.daily[f] for a in agents)).reshape(
            n, timeline.n_days).T
    if events is not None:
        # Daily TVG over the hours each vehicle was parked, summed as the vectorized stepper
        # does (the same kernel, so the two agree to the bit).
        kernels.parked_daily_tvg(chunk.headspace_gal, hours.per_gal_by_step, hours.fuel_index,
                                 events.parked, timeline.step_day, res.daily["tvg_g"])
    # Days on which nothing happened (inside a long drive) keep the previous day's load.
    for agent in agents:
        column = res.daily["load_end_g"][:, agent.i]
        forward_fill_days(column, agent.written, float(initial[agent.i]))
    for name in HOURLY_FIELDS:
        block_sums(chunk.weight * hourly[name], out=res.hourly[name])
    parked = events.parked if events is not None else np.ones((n_steps, n))
    block_sums(chunk.weight * parked, out=res.hourly["parked"])
    if on_hour is not None:
        for k in range(n_steps):
            on_hour(k, hourly["tvg_g"][k], hourly["tvv_g"][k], hourly["backpurge_g"][k],
                    hourly["load_g"][k])
    return res
