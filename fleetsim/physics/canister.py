"""The carbon canister's rule, stated once (DELTA report III.b–III.d; docs/model.md §3).

Two scalar functions compiled with Numba are the whole rule: :func:`warmed`, a warming hour
(load, breakthrough past f·K, a leak's direct share), and :func:`drawn_off`, the removal of a
share of the load (backpurge in a cooling hour, and the active purge of a drive). Every stepper
calls them: the fused fleet kernels (:mod:`fleetsim.engine.kernels`), the SimPy agents (one
vehicle's hour, called from Python) and the array functions below (:func:`warm`, :func:`cool`,
:func:`drive_purge`, :func:`hour_step`), which loop over arrays calling the same two functions.
Change the physics here and every engine follows.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

# "reassoc" lets LLVM vectorise the fleet kernels' block sums that inline these rules; no
# "contract": no fused multiply-adds, so every engine rounds the same (tested bit for bit).
_jit = numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc"})


class HourStep(NamedTuple):
    """What one hour did to each vehicle's canister [g]."""

    tvg_g: np.ndarray
    tvv_g: np.ndarray
    backpurge_g: np.ndarray
    load_g: np.ndarray


@_jit
def warmed(load_g, tvg_g, direct_g, capacity_g):
    """Load one vehicle's warming hour; what exceeds the effective capacity breaks through.

    ``total = L + (TVG − direct)``; ``L' = min(total, f·K)``; ``TVV = (total − L') + direct``.
    An ideal canister holds everything up to its capacity and vents every gram beyond it; a
    leaking vehicle's ``direct`` share of TVG goes straight to the air (MOVES' leak labels).

    Parameters
    ----------
    load_g : float
        Canister load before the hour [g].
    tvg_g : float
        Tank vapor generated this hour [g], >= 0.
    direct_g : float
        Vapor a leak vents past the canister [g], 0 <= direct_g <= tvg_g.
    capacity_g : float
        Effective capacity f·K [g], >= 0.

    Returns
    -------
    load_g, tvv_g : float
        New load [g] and tank vapor vented this hour [g].

    References
    ----------
    .. [1] DELTA report, sections III.b and III.d.i (Figure 2).
    .. [2] EPA MOVES5 cumTVVCoeffs leakEquation / leakFraction (docs/model.md §8).
    """
    total = load_g + (tvg_g - direct_g)
    new = min(total, capacity_g)
    return new, (total - new) + direct_g


@_jit
def drawn_off(load_g, share):
    """Take a share of one vehicle's load off: backpurge, or a drive's active purge.

    ``removed = L·share``; ``L' = L − removed``. A cooling hour's share is ``1 − retained``
    (:func:`backpurge_factor`); a drive's is its purge fraction. Vapor already vented is never
    recovered: only the stored load shrinks.

    Parameters
    ----------
    load_g : float
        Canister load before [g].
    share : float
        Share of the load removed, in [0, 1].

    Returns
    -------
    load_g, removed_g : float
        New load [g] and the mass removed [g] (returned to the tank, or drawn into the engine).

    References
    ----------
    .. [1] DELTA report, sections III.c and III.d.ii (Figures 4 and 6).
    """
    removed = load_g * share
    return load_g - removed, removed


@_jit
def _warm_each(load, tvg, direct, capacity, out_load, out_tvv):
    for i in range(load.shape[0]):
        out_load[i], out_tvv[i] = warmed(load[i], tvg[i], direct[i], capacity[i])


@_jit
def _draw_each(load, share, out_load, out_removed):
    for i in range(load.shape[0]):
        out_load[i], out_removed[i] = drawn_off(load[i], share[i])


def _flat(*arrays):
    """Return the arrays broadcast together, each a contiguous 1-D float array, and the shape."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    return [np.ascontiguousarray(a if a.shape == shape else np.broadcast_to(a, shape))
            .reshape(-1) for a in arrays], shape


def _outputs(shape, *outs):
    """Return the caller's ``out`` buffers (written in place: they must be contiguous).

    Or new arrays of ``shape``.
    """
    for out in outs:
        if out is not None and not out.flags.c_contiguous:
            raise ValueError("an out buffer must be a contiguous array")
    return [np.empty(shape) if out is None else out for out in outs]


def warm(load_g, tvg_g, effective_capacity_g, *, out_load=None, out_tvv=None):
    """Load a warming hour's vapor into arrays of canisters (:func:`warmed` for each).

    Parameters
    ----------
    load_g : array_like
        Canister load before the hour [g].
    tvg_g : array_like
        Tank vapor generated this hour [g], >= 0.
    effective_capacity_g : array_like
        Real-world capacity f·K [g], >= 0.
    out_load, out_tvv : numpy.ndarray, optional
        Buffers for the new load and the vented mass (in-place use).

    Returns
    -------
    load_g, tvv_g : numpy.ndarray
        New load [g] and tank vapor vented this hour [g].

    References
    ----------
    .. [1] DELTA report, sections III.b and III.d.i (Figure 2).
    """
    (load, tvg, cap), shape = _flat(load_g, tvg_g, effective_capacity_g)
    new, tvv = _outputs(shape, out_load, out_tvv)
    _warm_each(load, tvg, np.zeros_like(tvg), cap, new.reshape(-1), tvv.reshape(-1))
    return new, tvv


def leak(tvg_g, leak_share):
    """Split a leaking vehicle's warming-hour vapor into what loads and what leaks.

    ``direct = k·TVG`` goes straight to the air, the rest ``TVG − direct`` loads the canister
    (MOVES' leak labels L0…L11 give k); :func:`warmed` takes ``direct`` as it is.

    Parameters
    ----------
    tvg_g : array_like
        Tank vapor generated this hour [g].
    leak_share : array_like
        Share k of TVG vented directly, in [0, 1].

    Returns
    -------
    to_canister_g, direct_g : numpy.ndarray
        The vapor reaching the canister and the vapor vented directly [g].

    References
    ----------
    .. [1] EPA MOVES5 cumTVVCoeffs leakEquation / leakFraction (docs/model.md §8).
    """
    direct = np.multiply(leak_share, tvg_g)
    return np.subtract(tvg_g, direct), direct


def backpurge_factor(backpurge_fraction, drop_f, reference_drop_f):
    """Share of the load that stays after a cooling of ``drop_f`` degrees.

    ``(1 − bp) ^ (drop / ΔT_ref)``. Under the ``nightly`` rule ΔT_ref is the day's own sum of
    drops D_d (:func:`daily_drop_sums`), so each day removes exactly ``bp`` of the load however its
    cooling is split, as MOVES' ``(1 − bp)·min(X, K)`` does once a night; under the ``drop`` rule
    it is the scenario's fixed ``backpurge_reference_drop_f`` (docs/model.md §3).

    Parameters
    ----------
    backpurge_fraction : array_like
        Backpurge fraction per full diurnal cooling leg, in [0, 1].
    drop_f : array_like
        Temperature drop of the hour [°F], >= 0.
    reference_drop_f : array_like
        ΔT_ref [°F], > 0: D_d of the hour's day, or the fixed reference.

    Returns
    -------
    numpy.ndarray
        Retained share of the load, in [0, 1].

    References
    ----------
    .. [1] DELTA report, section III.c; EPA420-R-08-014 chapter 5 (marine canister backpurge).
    """
    return np.power(1.0 - np.asarray(backpurge_fraction, dtype=float),
                    np.asarray(drop_f, dtype=float) / reference_drop_f)


def daily_drop_sums(tank_f, steps_per_day: int = 24):
    """D_d of docs/model.md §3's ``nightly`` rule: a profile's hourly drops summed per clock day.

    Parameters
    ----------
    tank_f : array_like, shape (24·n_days + 1,)
        Tank temperature [°F] at clock hours 0 .. 24·n_days; step t (t = 1 ..) goes from hour
        t − 1 to hour t, and clock day d (from 1) holds steps 24(d − 1) + 1 .. 24d.

    Returns
    -------
    numpy.ndarray, shape (n_days,)
        Σ max(0, T[t − 1] − T[t]) over each day's 24 steps [°F] (0 for a day that never cools).

    References
    ----------
    .. [1] DELTA report, section III.c; fleetsim docs/model.md §3 (backpurge per diurnal).
    """
    t = np.asarray(tank_f, dtype=float)
    drops = np.maximum(0.0, t[:-1] - t[1:])
    return drops.reshape(-1, steps_per_day).sum(axis=1)


def _draw(load_g, share, out_load, out_removed):
    (load, share), shape = _flat(load_g, share)
    new, removed = _outputs(shape, out_load, out_removed)
    _draw_each(load, share, new.reshape(-1), removed.reshape(-1))
    return new, removed


def cool(load_g, retained_fraction, *, out_load=None, out_backpurge=None):
    """Backpurge arrays of canisters in a cooling hour (:func:`drawn_off` of ``1 − retained``).

    Parameters
    ----------
    load_g : array_like
        Canister load before the hour [g].
    retained_fraction : array_like
        Retained share of the load, from :func:`backpurge_factor`.
    out_load, out_backpurge : numpy.ndarray, optional
        Contiguous buffers for in-place use (``out_load`` may be ``load_g`` itself).

    Returns
    -------
    load_g, backpurge_g : numpy.ndarray
        New load [g] and the mass returned to the tank [g].

    References
    ----------
    .. [1] DELTA report, sections III.c and III.d.ii (Figures 4 and 6).
    """
    return _draw(load_g, np.subtract(1.0, retained_fraction), out_load, out_backpurge)


def drive_purge(load_g, purge_fraction, *, out_load=None, out_purged=None):
    """Purge arrays of canisters by a drive between parks (:func:`drawn_off` of the fraction).

    Parameters
    ----------
    load_g : array_like
        Canister load before the drive [g].
    purge_fraction : array_like
        Share of the load the drive draws into the engine, in [0, 1].
    out_load, out_purged : numpy.ndarray, optional
        Contiguous buffers for in-place use (``out_load`` may be ``load_g`` itself).

    Returns
    -------
    load_g, purged_g : numpy.ndarray
        New load [g] and the mass drawn into the engine [g].

    References
    ----------
    .. [1] DELTA report, section III.c (active purge); docs/model.md §3.
    """
    return _draw(load_g, purge_fraction, out_load, out_purged)


def hour_step(load_g, effective_capacity_g, tvg_g, t_prev_f, t_now_f, backpurge_fraction,
              reference_drop_f) -> HourStep:
    """One hour for an array of vehicles sharing the hour's tank temperatures.

    Warming (``t_now_f > t_prev_f``) loads ``tvg_g`` with breakthrough at the effective capacity;
    cooling backpurges by the drop; a flat hour changes nothing.

    Parameters
    ----------
    load_g : array_like
        Canister load [g].
    effective_capacity_g : array_like
        f·K [g].
    tvg_g : array_like
        This hour's tank vapor generated [g] (0 unless warming).
    t_prev_f, t_now_f : float
        Tank temperature at the start and end of the hour [°F].
    backpurge_fraction : array_like
        Per full cooling leg.
    reference_drop_f : float
        ΔT_ref [°F].

    Returns
    -------
    HourStep
        tvg_g, tvv_g, backpurge_g and the new load_g, each shaped like ``load_g``.

    References
    ----------
    .. [1] DELTA report, sections III.b–III.d; fleetsim docs/model.md §3.
    """
    load = np.asarray(load_g, dtype=float)
    zeros = np.zeros_like(load)
    if t_now_f > t_prev_f:
        tvg = np.broadcast_to(np.asarray(tvg_g, dtype=float), load.shape)
        new_load, tvv = warm(load, tvg, effective_capacity_g)
        return HourStep(np.array(tvg), tvv, zeros, new_load)
    if t_now_f < t_prev_f:
        retained = backpurge_factor(backpurge_fraction, t_prev_f - t_now_f, reference_drop_f)
        new_load, purged = cool(load, retained)
        return HourStep(zeros, zeros.copy(), purged, new_load)
    return HourStep(zeros, zeros.copy(), zeros.copy(), load.copy())
