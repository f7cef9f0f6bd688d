"""The carbon canister, one hour at a time, for arrays of vehicles (DELTA report III.b–III.d).

Each function is pure by default. The vectorized stepper passes ``out_*`` buffers to update its
state arrays in place (no per-hour allocation); the results are the same floating-point
operations either way, which is what lets the two steppers agree to rounding.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class HourStep(NamedTuple):
    """What one hour did to each vehicle's canister [g]."""

    tvg_g: np.ndarray
    tvv_g: np.ndarray
    backpurge_g: np.ndarray
    load_g: np.ndarray


def warm(load_g, tvg_g, effective_capacity_g, *, out_load=None, out_tvv=None, scratch=None):
    """Load a warming hour's vapor; what exceeds the effective capacity breaks through.

    ``L ← L + g``; ``TVV = max(0, L − f·K)``; ``L ← L − TVV`` (report III.b, III.d.i: an ideal
    canister holds everything up to its capacity and vents every gram beyond it).

    Parameters
    ----------
    load_g : array_like
        Canister load before the hour [g].
    tvg_g : array_like
        Tank vapor generated this hour [g], >= 0.
    effective_capacity_g : array_like
        Real-world capacity f·K [g], >= 0.
    out_load, out_tvv, scratch : numpy.ndarray, optional
        Buffers for the new load, the vented mass and the pre-breakthrough total (in-place use).

    Returns
    -------
    load_g, tvv_g : numpy.ndarray
        New load [g] and tank vapor vented this hour [g].

    References
    ----------
    .. [1] DELTA report, sections III.b and III.d.i (Figure 2).
    """
    if type(load_g) is float and type(tvg_g) is float and type(effective_capacity_g) is float:
        # One vehicle's hour (the agents stepper): the same IEEE operations on Python floats.
        total = load_g + tvg_g
        new = min(total, effective_capacity_g)
        return new, total - new
    total = np.add(load_g, tvg_g, out=scratch)
    new_load = np.minimum(total, effective_capacity_g, out=out_load)
    tvv = np.subtract(total, new_load, out=out_tvv)
    return new_load, tvv


def leak(tvg_g, leak_share):
    """A leaking vehicle's warming hour: ``direct = k·TVG`` goes straight to the air, the rest
    ``TVG − direct`` loads the canister as usual (MOVES' leak labels L0…L11 give k).

    Returns
    -------
    to_canister_g, direct_g : numpy.ndarray
        The vapor reaching the canister and the vapor vented directly [g].

    References
    ----------
    .. [1] EPA MOVES5 cumTVVCoeffs leakEquation / leakFraction (shared/moves/README.md).
    """
    if type(tvg_g) is float and type(leak_share) is float:
        direct = leak_share * tvg_g
        return tvg_g - direct, direct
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


def cool(load_g, retained_fraction, *, out_load=None, out_backpurge=None):
    """Backpurge during a cooling hour: fresh air strips ``1 − retained`` of the load.

    Vapor already vented is never recovered (report III.d.ii); only the stored load shrinks.

    Parameters
    ----------
    load_g : array_like
        Canister load before the hour [g].
    retained_fraction : array_like
        From :func:`backpurge_factor`.
    out_load, out_backpurge : numpy.ndarray, optional
        Buffers for in-place use (``out_load`` may be ``load_g`` itself).

    Returns
    -------
    load_g, backpurge_g : numpy.ndarray
        New load [g] and the mass returned to the tank [g].

    References
    ----------
    .. [1] DELTA report, sections III.c and III.d.ii (Figures 4 and 6).
    """
    if type(load_g) is float and type(retained_fraction) is float:
        purged = load_g * (1.0 - retained_fraction)
        return load_g - purged, purged
    purged = np.multiply(load_g, np.subtract(1.0, retained_fraction), out=out_backpurge)
    new_load = np.subtract(load_g, purged, out=out_load)
    return new_load, purged


def drive_purge(load_g, purge_fraction, *, out_load=None, out_purged=None):
    """Active purge by a drive between parks: ``L ← L · (1 − purge_fraction)``.

    Returns
    -------
    load_g, purged_g : numpy.ndarray
        New load [g] and the mass drawn into the engine [g].
    """
    if type(load_g) is float and type(purge_fraction) is float:
        purged = load_g * purge_fraction
        return load_g - purged, purged
    purged = np.multiply(load_g, purge_fraction, out=out_purged)
    new_load = np.subtract(load_g, purged, out=out_load)
    return new_load, purged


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
