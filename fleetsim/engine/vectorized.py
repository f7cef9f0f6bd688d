"""The ``vectorized`` stepper: one SimPy process steps the whole chunk's state arrays each hour.

Everything shared by the vehicles of an hour is computed once: the tank temperatures, the
Wade–Reddy term per gallon for each distinct fuel, the backpurge retention for each distinct
backpurge fraction. State lives in float64 arrays updated in place by the fused canister kernels
(one pass over memory per hour, which also reduces the fleet's weighted sums), so an hour
allocates nothing of fleet size unless per-vehicle hourly rows were asked for.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import simpy

from fleetsim.activity import StepEvents
from fleetsim.engine import kernels
from fleetsim.engine.results import (
    REDUCTION_BLOCK,
    ChunkResult,
    forward_fill_days,
    trace_count,
    weighted_block_sums,
)
from fleetsim.engine.timeline import Drive, Timeline
from fleetsim.fleet import FleetChunk
from fleetsim.physics import canister
from fleetsim.physics.vapor import tank_vapor_generated

#: on_hour(step_index, tvg_g, tvv_g, backpurge_g, load_g), arrays over the chunk's vehicles.
HourCallback = Callable[[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]


def distinct_rows(*columns: np.ndarray):
    """Distinct value combinations of the columns and each vehicle's row, fast when all agree."""
    if all(len(c) == 0 or c.min() == c.max() for c in columns):
        return (np.array([[c[0] if len(c) else 0.0 for c in columns]]),
                np.zeros(len(columns[0]), dtype=np.intp))
    values, index = np.unique(np.stack(columns, axis=1), axis=0, return_inverse=True)
    return values, index.ravel()


def unit_tvg_by_fuel(chunk: FleetChunk, timeline: Timeline, pressure_inhg: float):
    """TVG per gallon of headspace [g/gal] of every park step for each distinct fuel.

    Returns
    -------
    per_gal : numpy.ndarray, shape (n_fuels, n_steps)
    fuel_index : numpy.ndarray, shape (n_vehicles,)
        Row of ``per_gal`` for each vehicle.
    """
    fuels, fuel_index = distinct_rows(chunk.rvp_psi, chunk.ethanol_pct)
    per_gal = np.atleast_2d(tank_vapor_generated(
        fuels[:, :1], timeline.t_prev_f[None, :], timeline.t_now_f[None, :],
        ethanol_pct=fuels[:, 1:], pressure_inhg=pressure_inhg, warn_key=None))
    fuel_index = fuel_index.ravel()
    vents = chunk.vents
    if not vents.all():
        # Diesel and electric vehicles (docs/model.md §8): a "fuel" of their own that generates
        # nothing, so both steppers give them 0 g without a branch of their own.
        per_gal = np.vstack([per_gal, np.zeros((1, per_gal.shape[1]))])
        fuel_index = np.where(vents, fuel_index, len(fuels))
    return per_gal, fuel_index


@dataclass(frozen=True)
class _ChunkTerms:
    """What a chunk's vehicles share, computed once per chunk and timeline."""

    per_gal: np.ndarray  # (n_fuels, n_steps) TVG per gallon [g/gal] (unit_tvg_by_fuel)
    per_gal_by_step: np.ndarray  # the same, one row of fuels per park step
    fuel_index: np.ndarray  # each vehicle's fuel, the narrowest unsigned integers
    bp_values: np.ndarray  # the distinct backpurge fractions
    bp_index: np.ndarray  # each vehicle's
    leak: np.ndarray | None  # each vehicle's leak share; None when nothing leaks

    @classmethod
    def of(cls, chunk: FleetChunk, timeline: Timeline, pressure_inhg: float) -> _ChunkTerms:
        per_gal, fuel_index = unit_tvg_by_fuel(chunk, timeline, pressure_inhg)
        # Backpurge retention is computed per distinct fraction (like the fuels), always through
        # the same array path, so a value does not depend on which other vehicles share the chunk.
        bp_values, bp_index = distinct_rows(chunk.backpurge_fraction)
        share = chunk.leak_share
        return cls(per_gal, np.ascontiguousarray(per_gal.T),
                   kernels.small_index(fuel_index, per_gal.shape[0]), bp_values[:, 0],
                   kernels.small_index(bp_index, len(bp_values)),
                   # None: the kernels are then compiled without the leak arithmetic.
                   share if share is not None and share.any() else None)


def _initial(initial_load_g, n: int) -> np.ndarray:
    return np.array(np.broadcast_to(np.asarray(initial_load_g, dtype=float), (n,)))


def final_loads(chunk: FleetChunk, timeline: Timeline, *, pressure_inhg: float,
                initial_load_g: float | np.ndarray, events: StepEvents) -> np.ndarray:
    """Each vehicle's canister load [g] at the end of a park timeline with per-vehicle
    activity, nothing else recorded: the spin-up days (docs/model.md §8), which no output reports.

    The loads :func:`run_chunk` ends with, bit for bit (tests/test_engine.py): the same
    operations on each vehicle in the same order (:func:`~fleetsim.engine.kernels.
    park_loads`), without the sums and records of every hour. One SimPy process steps it, a
    day at a time.
    """
    if any(isinstance(segment, Drive) for segment in timeline.segments):
        raise ValueError("final_loads steps parks only; drives go through run_chunk")
    terms = _ChunkTerms.of(chunk, timeline, pressure_inhg)
    t_prev, t_now = timeline.t_prev_f, timeline.t_now_f
    direction = np.sign(t_now - t_prev).astype(np.int8)
    retained = np.ones((timeline.n_steps, len(terms.bp_values)))
    for k in np.flatnonzero(direction < 0):  # each hour as run_chunk computes it
        retained[k] = canister.backpurge_factor(terms.bp_values, t_prev[k] - t_now[k],
                                                timeline.reference_drop_f[k])
    load = _initial(initial_load_g, len(chunk))
    fleet_arrays = kernels.fleet_arrays(load, chunk.headspace_gal, terms.fuel_index,
                                        terms.bp_index, chunk.effective_capacity_g, chunk.weight)
    days = np.flatnonzero(timeline.day_last_step) + 1  # each day's steps end here

    def fleet(env: simpy.Environment):
        for k0, k1 in zip(np.concatenate([[0], days[:-1]]), days):
            yield env.timeout(int(k1 - k0))
            kernels.park_loads(fleet_arrays, terms.leak,
                               (direction, terms.per_gal_by_step, retained), events.parked,
                               (events.purge_offsets, events.purge_vehicle,
                                events.purge_retained), int(k0), int(k1))

    env = simpy.Environment()
    env.process(fleet(env))
    env.run()
    return load


def run_chunk(chunk: FleetChunk, timeline: Timeline, *, pressure_inhg: float,
              initial_load_g: float | np.ndarray, trace_vehicles: int = 0,
              on_hour: HourCallback | None = None,
              events: StepEvents | None = None) -> ChunkResult:
    """Simulate one chunk of vehicles through the timeline; see :class:`ChunkResult`.

    With ``events`` (per-vehicle activity) a vehicle driving through a step skips it, and the
    drive purges of the trips ending in a step follow that step (fleetsim.physics.trips).
    """
    stepper = _Stepper(chunk, timeline, pressure_inhg, initial_load_g, trace_vehicles,
                       on_hour, events)
    env = simpy.Environment()
    env.process(stepper.fleet(env))
    env.run()
    stepper.finish()
    return stepper.res


class _Stepper:
    """One chunk stepped through a timeline by :func:`run_chunk`: its state, and what each
    hour, each drive and the run's end do to it."""

    def __init__(self, chunk: FleetChunk, timeline: Timeline, pressure_inhg: float,
                 initial_load_g, trace_vehicles: int, on_hour: HourCallback | None,
                 events: StepEvents | None):
        n = len(chunk)
        self.chunk, self.timeline, self.events, self.on_hour = chunk, timeline, events, on_hour
        self.initial_load_g = initial_load_g
        self.n_trace = trace_count(chunk.start, n, trace_vehicles)
        self.res = ChunkResult.empty(timeline.n_days, n, timeline.n_steps, self.n_trace,
                                     chunk.weight)
        self.terms = _ChunkTerms.of(chunk, timeline, pressure_inhg)
        self.load = _initial(initial_load_g, n)
        self.fleet_arrays = kernels.fleet_arrays(
            self.load, chunk.headspace_gal, self.terms.fuel_index, self.terms.bp_index,
            chunk.effective_capacity_g, chunk.weight)
        # Per-vehicle hours are rebuilt only for the vehicles someone asked for: all of them
        # for on_hour, else just the traced ones at the head of the chunk (a slice).
        self.span = n if on_hour is not None else self.n_trace
        self.before = np.zeros(self.span) if self.span else None
        self.zeros = np.zeros(self.span)
        self.written = np.zeros(timeline.n_days, dtype=bool)
        # Block sums of w·L as of now: each hour's come from the kernel, or, for a cooling hour
        # with one backpurge fraction, from the previous hour's (Σ w·L' = r·Σ w·L by block).
        self.load_blocks = weighted_block_sums(chunk.weight, self.load,
                                               out=np.zeros(len(self.res.weight)))
        self.flow = np.zeros(n)

    def record(self, k: int, tvg, tvv, purged) -> None:
        traces, n_trace = self.res.traces, self.n_trace
        if n_trace:
            traces["tvg_g"][:, k] = tvg[:n_trace]
            traces["tvv_g"][:, k] = tvv[:n_trace]
            traces["load_g"][:, k] = self.load[:n_trace]
        if self.on_hour is not None:
            self.on_hour(k, tvg, tvv, purged, self.load)

    def remember(self) -> None:
        if self.before is not None:
            self.before[:] = self.load[:self.span]

    def retained(self, k: int) -> np.ndarray:
        """Step k's retained share for each distinct backpurge fraction (a cooling step)."""
        tl = self.timeline
        return canister.backpurge_factor(self.terms.bp_values, tl.t_prev_f[k] - tl.t_now_f[k],
                                         tl.reference_drop_f[k])

    def unit_tvg(self, k: int) -> np.ndarray:
        """Step k's TVG per gallon of the vehicles whose hours are rebuilt [g/gal]."""
        return self.terms.per_gal_by_step[k][self.terms.fuel_index[:self.span]]

    def step(self, k: int) -> None:
        """Park step k of a fleet that is parked throughout."""
        tl, daily, hourly = self.timeline, self.res.daily, self.res.hourly
        hourly["parked"][k] = self.res.weight
        d, span, before, zeros = tl.step_day[k], self.span, self.before, self.zeros
        if tl.t_now_f[k] > tl.t_prev_f[k]:
            self.remember()
            kernels.warm_hour(self.fleet_arrays, self.terms.per_gal_by_step[k],
                              daily["tvv_g"][d], (REDUCTION_BLOCK, hourly["tvg_g"][k],
                                                  hourly["tvv_g"][k], hourly["load_g"][k]),
                              self.terms.leak)
            self.load_blocks[:] = hourly["load_g"][k]
            if before is not None:
                tvg = self.chunk.headspace_gal[:span] * self.unit_tvg(k)
                self.record(k, tvg, before + tvg - self.load[:span], zeros)
        elif tl.t_now_f[k] < tl.t_prev_f[k]:
            self.remember()
            self.cool(k, d, self.retained(k))
            if before is not None:
                self.record(k, zeros, zeros, before - self.load[:span])
        else:
            hourly["load_g"][k] = self.load_blocks
            if before is not None:
                self.record(k, zeros, zeros, zeros)
        self.end_step(k, d)

    def cool(self, k: int, d: int, retained: np.ndarray) -> None:
        """A cooling step of a fleet parked throughout."""
        daily, hourly = self.res.daily, self.res.hourly
        if len(self.terms.bp_values) == 1:
            kernels.cool_hour_uniform(self.load, retained[0], daily["backpurge_g"][d])
            np.multiply(self.load_blocks, 1.0 - retained[0], out=hourly["backpurge_g"][k])
            np.subtract(self.load_blocks, hourly["backpurge_g"][k], out=self.load_blocks)
            hourly["load_g"][k] = self.load_blocks
        else:
            kernels.cool_hour(self.fleet_arrays, retained, daily["backpurge_g"][d],
                              (REDUCTION_BLOCK, hourly["backpurge_g"][k], hourly["load_g"][k]))
            self.load_blocks[:] = hourly["load_g"][k]

    def end_step(self, k: int, d: int) -> None:
        if self.timeline.day_last_step[k]:
            self.res.daily["load_end_g"][d] = self.load
            self.written[d] = True

    def step_masked(self, k: int) -> None:
        """The hour for the vehicles parked in it, then the drive purges ending in it."""
        tl, events, daily, hourly = self.timeline, self.events, self.res.daily, self.res.hourly
        d, parked, span = tl.step_day[k], events.parked[k], self.span
        warming, cooling = tl.t_now_f[k] > tl.t_prev_f[k], tl.t_now_f[k] < tl.t_prev_f[k]
        self.remember()
        if warming:
            kernels.warm_hour(self.fleet_arrays, self.terms.per_gal_by_step[k],
                              daily["tvv_g"][d], (REDUCTION_BLOCK, hourly["tvg_g"][k],
                                                  hourly["tvv_g"][k], hourly["load_g"][k]),
                              self.terms.leak, parked, hourly["parked"][k])
        elif cooling:
            kernels.cool_hour(self.fleet_arrays, self.retained(k), daily["backpurge_g"][d],
                              (REDUCTION_BLOCK, hourly["backpurge_g"][k], hourly["load_g"][k]),
                              parked, hourly["parked"][k])
        else:
            kernels.flat_hour_masked(self.load, self.chunk.weight, parked, REDUCTION_BLOCK,
                                     hourly["load_g"][k], hourly["parked"][k])
        if self.before is not None:
            tvg = np.where(parked[:span], self.chunk.headspace_gal[:span] * self.unit_tvg(k)
                           if warming else 0.0, 0.0)
            tvv = self.before + tvg - self.load[:span] if warming else self.zeros
            purged = self.before - self.load[:span] if cooling else self.zeros
        lo, hi = events.purge_offsets[k], events.purge_offsets[k + 1]
        if hi > lo:
            kernels.drive_purges(self.load, events.purge_vehicle[lo:hi],
                                 events.purge_retained[lo:hi], self.chunk.weight,
                                 daily["drive_purge_g"][d], REDUCTION_BLOCK, hourly["load_g"][k])
        self.load_blocks[:] = hourly["load_g"][k]
        if self.before is not None:
            self.record(k, tvg, tvv, purged)
        self.end_step(k, d)

    def drive(self, event: Drive) -> None:
        """A fleet-wide drive between parks (docs/model.md §3)."""
        daily = self.res.daily
        canister.drive_purge(self.load, event.purge_fraction, out_load=self.load,
                             out_purged=self.flow)
        weighted_block_sums(self.chunk.weight, self.load, out=self.load_blocks)
        daily["drive_purge_g"][event.day] += self.flow
        daily["load_end_g"][event.day] = self.load
        self.written[event.day] = True

    def fleet(self, env: simpy.Environment):
        """The chunk's one SimPy process: the timeline's parks hour by hour, and its drives."""
        step = self.step if self.events is None else self.step_masked
        for segment in self.timeline.segments:
            if isinstance(segment, Drive):
                self.drive(segment)
                if segment.hours:
                    yield env.timeout(segment.hours)
            else:
                for k in range(segment[1], segment[2]):
                    yield env.timeout(1)
                    step(k)

    def finish(self) -> None:
        """Each day's TVG, and the loads of days that ended while driving."""
        tl, daily, terms, headspace = self.timeline, self.res.daily, self.terms, \
            self.chunk.headspace_gal
        if self.events is not None:
            kernels.parked_daily_tvg(headspace, terms.per_gal_by_step, terms.fuel_index,
                                     self.events.parked, tl.step_day, daily["tvg_g"])
        else:
            # Daily TVG from the per-gallon terms: S · Σ_day g, one multiply per day.
            per_gal = terms.per_gal
            per_gal_day = np.zeros((per_gal.shape[0], tl.n_days))
            np.add.at(per_gal_day.T, tl.step_day, per_gal.T)
            for d in range(tl.n_days):
                np.multiply(headspace, per_gal_day[terms.fuel_index, d] if per_gal.shape[0] > 1
                            else per_gal_day[0, d], out=daily["tvg_g"][d])
        forward_fill_days(daily["load_end_g"], self.written, self.initial_load_g)
