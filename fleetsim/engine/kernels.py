"""The canister hour of :mod:`fleetsim.physics.canister`, fused into one pass over a chunk.

The rule itself is :func:`~fleetsim.physics.canister.warmed` and
:func:`~fleetsim.physics.canister.drawn_off`; these kernels only walk a chunk's vehicles,
gather each one's fuel and backpurge share, and reduce the weighted block sums on the way.

The vectorized stepper spends its time streaming fleet-sized arrays through memory; NumPy needs
a pass per operation (TVG, load, clamp, vented, daily total, two weighted sums), these kernels do
the same floating-point operations in the same order in a single pass per hour and also reduce
the weighted block sums of the fleet on the way. ``tests/test_canister_kernels.py`` checks them
against the NumPy functions on random arrays. Numba compiles them on first use and caches the
machine code beside this file.
"""

from __future__ import annotations

import numba
import numpy as np

from fleetsim.physics.canister import drawn_off, warmed

# "reassoc" lets LLVM vectorise the block sums (their order is fixed by the block layout, so
# still deterministic and chunk-independent); no "contract": no fused multiply-adds, so the
# element-wise results round exactly as the NumPy functions do (tested bit for bit).
_jit = numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc"})


@_jit
def warm_hour(fleet, per_gal, daily_tvv, sums, leak=None, parked=None, block_parked=None):
    """One warming hour, in place: ``tvg = S·g``; ``total = L + tvg``; ``L = min(total, f·K)``;
    ``tvv = total − L``; ``daily_tvv += tvv``; block sums of w·tvg, w·tvv and w·L.

    ``fleet`` is the chunk's ``(load, headspace_gal, fuel_index, bp_index, capacity_g,
    weight)`` (:func:`fleet_arrays`), ``sums`` the ``(block, block_tvg, block_tvv,
    block_load)`` to fill.

    ``per_gal`` holds this hour's TVG per gallon for each distinct fuel, ``fuel_index`` each
    vehicle's fuel (report III.b, III.d.i; see :func:`fleetsim.physics.canister.warm`).
    ``leak`` holds each vehicle's leak share (:func:`fleetsim.physics.canister.leak`).
    ``parked`` (per-vehicle activity) marks the vehicles parked in the hour; the others skip
    it, and ``block_parked`` gets the parked weight. Without them (nothing leaks, everyone is
    parked) Numba compiles the loop without that arithmetic.
    """
    load, headspace_gal, fuel_index, _, capacity_g, weight = fleet
    block, block_tvg, block_tvv, block_load = sums
    n = load.shape[0]
    # A loop-invariant test: LLVM unswitches it, so one fuel gets a loop without the gather.
    uniform, g0 = per_gal.shape[0] == 1, per_gal[0]
    for b in range(block_tvv.shape[0]):
        s_tvg = 0.0
        s_tvv = 0.0
        s_load = 0.0
        s_parked = 0.0
        for i in range(b * block, min(n, (b + 1) * block)):
            if parked is not None:
                if not parked[i]:
                    s_load += weight[i] * load[i]
                    continue
                s_parked += weight[i]
            tvg = headspace_gal[i] * (g0 if uniform else per_gal[fuel_index[i]])
            new, tvv = warmed(load[i], tvg, 0.0 if leak is None else leak[i] * tvg,
                               capacity_g[i])
            load[i] = new
            daily_tvv[i] += tvv
            s_tvg += weight[i] * tvg
            s_tvv += weight[i] * tvv
            s_load += weight[i] * new
        block_tvg[b] = s_tvg
        block_tvv[b] = s_tvv
        block_load[b] = s_load
        if block_parked is not None:
            block_parked[b] = s_parked


@_jit
def cool_hour(fleet, retained, daily_backpurge, sums, parked=None, block_parked=None):
    """One cooling hour, in place: ``purged = L·(1 − r)``; ``L = L − purged``;
    ``daily_backpurge += purged``; block sums of w·purged and w·L.

    ``retained`` holds the retained share for each distinct backpurge fraction, the fleet's
    ``bp_index`` each vehicle's (report III.c; see :func:`fleetsim.physics.canister.cool`);
    ``fleet`` as in :func:`warm_hour`, ``sums`` the ``(block, block_backpurge, block_load)`` to
    fill; ``parked`` and ``block_parked`` as in :func:`warm_hour`.
    """
    load, _, _, bp_index, _, weight = fleet
    block, block_backpurge, block_load = sums
    n = load.shape[0]
    uniform, r0 = retained.shape[0] == 1, retained[0]
    for b in range(block_load.shape[0]):
        s_bp = 0.0
        s_load = 0.0
        s_parked = 0.0
        for i in range(b * block, min(n, (b + 1) * block)):
            if parked is not None:
                if not parked[i]:
                    s_load += weight[i] * load[i]
                    continue
                s_parked += weight[i]
            new, purged = drawn_off(load[i], 1.0 - (r0 if uniform else retained[bp_index[i]]))
            load[i] = new
            daily_backpurge[i] += purged
            s_bp += weight[i] * purged
            s_load += weight[i] * new
        block_backpurge[b] = s_bp
        block_load[b] = s_load
        if block_parked is not None:
            block_parked[b] = s_parked


@_jit
def cool_hour_uniform(load, retained, daily_backpurge):
    """A cooling hour for vehicles that share one backpurge fraction, in place:
    ``purged = L·(1 − r)``; ``L = L − purged``; ``daily_backpurge += purged``.

    No weights and no sums: with one retained share r, the fleet's sums follow from the last
    hour's, ``Σ w·purged = (1 − r)·Σ w·L`` (the stepper does that per block), which halves the
    memory this hour streams.
    """
    keep = 1.0 - retained
    for i in range(load.shape[0]):
        load[i], purged = drawn_off(load[i], keep)
        daily_backpurge[i] += purged


def fleet_arrays(load, headspace_gal, fuel_index, bp_index, capacity_g, weight) -> tuple:
    """The chunk's per-vehicle arrays as the kernels take them, in their order."""
    return (load, headspace_gal, fuel_index, bp_index, capacity_g, weight)


def small_index(index: np.ndarray, n_values: int) -> np.ndarray:
    """The narrowest unsigned integer copy of an index array (less memory to stream)."""
    dtype = np.uint8 if n_values <= 256 else np.uint16 if n_values <= 65536 else np.uint32
    return index.astype(dtype)


# Per-vehicle activity (fleetsim/activity.py): the same hours, for vehicles parked in them only.
# A vehicle driving through a step (parked == 0) is skipped: no TVG, no vent, no backpurge.


@_jit
def flat_hour_masked(load, weight, parked, block, block_load, block_parked):
    """A flat hour: nothing changes; the weighted load and parked sums of each block."""
    n = load.shape[0]
    for b in range(block_load.shape[0]):
        s_load = 0.0
        s_parked = 0.0
        for i in range(b * block, min(n, (b + 1) * block)):
            s_load += weight[i] * load[i]
            if parked[i]:
                s_parked += weight[i]
        block_load[b] = s_load
        block_parked[b] = s_parked


@_jit
def drive_purges(load, vehicles, retained, weight, daily_drive_purge, block, block_load):
    """Trips ending in this step, in order: ``purged = L·(1 − r)``; ``L = L − purged`` (as
    :func:`fleetsim.physics.canister.drive_purge`); the blocks' weighted load follows."""
    for j in range(vehicles.shape[0]):
        i = vehicles[j]
        load[i], purged = drawn_off(load[i], 1.0 - retained[j])
        daily_drive_purge[i] += purged
        block_load[i // block] -= weight[i] * purged


@_jit
def parked_daily_tvg(headspace_gal, per_gal_by_step, fuel_index, parked, step_day, out):
    """Daily TVG of each vehicle over the steps it is parked in: ``S · Σ g`` per day, the sum in
    step order (so a vehicle parked all day gets the parked run's ``S · Σ_day g`` exactly).
    Step by step across the fleet, each vehicle's sum in its own slot: ``parked`` is stored a
    step to a row, and a walk down each vehicle's column missed the cache at every step."""
    n_steps, n = parked.shape
    uniform = per_gal_by_step.shape[1] == 1
    total = np.zeros(n)
    k = 0
    while k < n_steps:
        d = step_day[k]
        total[:] = 0.0
        while k < n_steps and step_day[k] == d:
            row, g = parked[k], per_gal_by_step[k]
            for i in range(n):
                if row[i]:
                    total[i] += g[0 if uniform else fuel_index[i]]
            k += 1
        for i in range(n):
            out[d, i] = headspace_gal[i] * total[i]


@_jit
def park_loads(fleet, leak, steps, parked, purges, k0, k1):
    """Steps ``k0 .. k1`` of per-vehicle activity for the loads alone, in place: each step's
    warming (``direction`` 1) or cooling (−1) of the vehicles parked in it, as
    :func:`warm_hour` and :func:`cool_hour` do it, then its drive purges as
    :func:`drive_purges`; a flat step (0) changes nothing. The same operations on each vehicle
    in the same order (:func:`_warmed`, :func:`_drawn_off`), so the same loads bit for bit;
    nothing is summed or recorded.

    For days no output reports (the spin-up, docs/model.md §8): the hour-by-hour kernels' sums
    and records, and a call per hour, are most of their cost. ``retained_by_step[k]`` holds
    step k's retained share for each distinct backpurge fraction (``bp_index``),
    ``per_gal_by_step[k]`` its TVG per gallon for each distinct fuel (``fuel_index``).
    ``fleet`` as in :func:`warm_hour`; ``steps`` is ``(direction, per_gal_by_step,
    retained_by_step)``, ``purges`` the activity's ``(purge_offsets, purge_vehicle,
    purge_retained)``.
    """
    load, headspace_gal, fuel_index, bp_index, capacity_g, _ = fleet
    direction, per_gal_by_step, retained_by_step = steps
    purge_offsets, purge_vehicle, purge_retained = purges
    n = load.shape[0]
    uniform_fuel = per_gal_by_step.shape[1] == 1
    uniform_bp = retained_by_step.shape[1] == 1
    for k in range(k0, k1):
        row = parked[k]
        if direction[k] > 0:
            g = per_gal_by_step[k]
            g0 = g[0]
            for i in range(n):
                if row[i]:
                    tvg = headspace_gal[i] * (g0 if uniform_fuel else g[fuel_index[i]])
                    load[i] = warmed(load[i], tvg, 0.0 if leak is None else leak[i] * tvg,
                                      capacity_g[i])[0]
        elif direction[k] < 0:
            r = retained_by_step[k]
            r0 = r[0]
            for i in range(n):
                if row[i]:
                    load[i] = drawn_off(load[i],
                                         1.0 - (r0 if uniform_bp else r[bp_index[i]]))[0]
        for j in range(purge_offsets[k], purge_offsets[k + 1]):
            i = purge_vehicle[j]
            load[i] = drawn_off(load[i], 1.0 - purge_retained[j])[0]
