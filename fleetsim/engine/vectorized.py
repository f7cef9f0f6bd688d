"""The ``vectorized`` stepper: one SimPy process steps the whole chunk's state arrays each hour.

Everything shared by the vehicles of an hour is computed once: the tank temperatures, the
Wade–Reddy term per gallon for each distinct fuel, the backpurge retention for a common
backpurge fraction. State lives in float64 arrays updated in place through the physics
functions' ``out=`` buffers, so an hour allocates nothing of fleet size.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import simpy

from fleetsim.engine.results import ChunkResult, block_sums, forward_fill_days, trace_count
from fleetsim.engine.timeline import Drive, Timeline
from fleetsim.fleet import FleetChunk
from fleetsim.physics import canister
from fleetsim.physics.vapor import tank_vapor_generated

#: on_hour(step_index, tvg_g, tvv_g, backpurge_g, load_g), arrays over the chunk's vehicles.
HourCallback = Callable[[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]


def unit_tvg_by_fuel(chunk: FleetChunk, timeline: Timeline, pressure_inhg: float):
    """TVG per gallon of headspace [g/gal] of every park step for each distinct fuel.

    Returns
    -------
    per_gal : numpy.ndarray, shape (n_fuels, n_steps)
    fuel_index : numpy.ndarray, shape (n_vehicles,)
        Row of ``per_gal`` for each vehicle.
    """
    fuels, fuel_index = np.unique(np.stack([chunk.rvp_psi, chunk.ethanol_pct], axis=1), axis=0,
                                  return_inverse=True)
    per_gal = tank_vapor_generated(fuels[:, :1], timeline.t_prev_f[None, :],
                                   timeline.t_now_f[None, :], ethanol_pct=fuels[:, 1:],
                                   pressure_inhg=pressure_inhg)
    return np.atleast_2d(per_gal), fuel_index.ravel()


def run_chunk(chunk: FleetChunk, timeline: Timeline, *, pressure_inhg: float,
              initial_load_g: float, trace_vehicles: int = 0,
              on_hour: HourCallback | None = None) -> ChunkResult:
    """Simulate one chunk of vehicles through the timeline; see :class:`ChunkResult`."""
    n, n_steps = len(chunk), timeline.n_steps
    n_trace = trace_count(chunk.start, n, trace_vehicles)
    w = chunk.weight
    res = ChunkResult.empty(timeline.n_days, n, n_steps, n_trace, w)
    headspace, capacity = chunk.headspace_gal, chunk.effective_capacity_g
    per_gal, fuel_index = unit_tvg_by_fuel(chunk, timeline, pressure_inhg)
    one_fuel = per_gal.shape[0] == 1
    # Backpurge retention is computed per distinct fraction (like the fuels), always through the
    # same array path, so a value does not depend on which other vehicles share the chunk.
    bp_values, bp_index = np.unique(chunk.backpurge_fraction, return_inverse=True)
    one_bp = len(bp_values) == 1
    t_prev, t_now = timeline.t_prev_f, timeline.t_now_f
    day, day_end = timeline.step_day, timeline.day_last_step

    load = np.full(n, initial_load_g)
    tvg, tvv, flow, scratch, weighted = (np.zeros(n) for _ in range(5))
    zeros = np.zeros(n)
    written = np.zeros(timeline.n_days, dtype=bool)
    daily, hourly, traces = res.daily, res.hourly, res.traces

    def weighted_sums(name: str, k: int, values: np.ndarray) -> None:
        np.multiply(w, values, out=weighted)
        block_sums(weighted, out=hourly[name][k])

    def step(k: int) -> None:
        d = day[k]
        vented, purged = zeros, zeros
        if t_now[k] > t_prev[k]:
            g = per_gal[0, k] if one_fuel else per_gal[fuel_index, k]
            np.multiply(headspace, g, out=tvg)
            canister.warm(load, tvg, capacity, out_load=load, out_tvv=tvv, scratch=scratch)
            daily["tvv_g"][d] += tvv
            weighted_sums("tvg_g", k, tvg)
            weighted_sums("tvv_g", k, tvv)
            vented = tvv
        elif t_now[k] < t_prev[k]:
            drop = t_prev[k] - t_now[k]
            retained = canister.backpurge_factor(bp_values, drop, timeline.reference_drop_f)
            canister.cool(load, retained[0] if one_bp else retained[bp_index], out_load=load,
                          out_backpurge=flow)
            daily["backpurge_g"][d] += flow
            weighted_sums("backpurge_g", k, flow)
            purged = flow
        weighted_sums("load_g", k, load)
        if n_trace:
            traces["tvg_g"][:, k] = tvg[:n_trace] if vented is tvv else 0.0
            traces["tvv_g"][:, k] = vented[:n_trace]
            traces["load_g"][:, k] = load[:n_trace]
        if on_hour is not None:
            on_hour(k, tvg if vented is tvv else zeros, vented, purged, load)
        if day_end[k]:
            daily["load_end_g"][d] = load
            written[d] = True

    def drive(event: Drive) -> None:
        canister.drive_purge(load, event.purge_fraction, out_load=load, out_purged=flow)
        daily["drive_purge_g"][event.day] += flow
        daily["load_end_g"][event.day] = load
        written[event.day] = True

    def fleet(env: simpy.Environment):
        for segment in timeline.segments:
            if isinstance(segment, Drive):
                drive(segment)
                if segment.hours:
                    yield env.timeout(segment.hours)
            else:
                for k in range(segment[1], segment[2]):
                    yield env.timeout(1)
                    step(k)

    env = simpy.Environment()
    env.process(fleet(env))
    env.run()

    # Daily TVG from the per-gallon terms: S · Σ_day g, one multiply per day instead of per hour.
    per_gal_day = np.zeros((per_gal.shape[0], timeline.n_days))
    np.add.at(per_gal_day.T, day, per_gal.T)
    for d in range(timeline.n_days):
        daily["tvg_g"][d] = headspace * (per_gal_day[0, d] if one_fuel
                                         else per_gal_day[fuel_index, d])
    forward_fill_days(daily["load_end_g"], written, initial_load_g)
    return res
