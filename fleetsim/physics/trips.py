"""What a trip does to a parked vehicle's hours (docs/conventions.md).

A trip occupies clock hours [a, b), a = 24·(day − 1) + start_min/60, b = a + duration_min/60.
A park step (t − 1, t] that lies wholly inside [a, b] is skipped: no TVG, no vent, no backpurge,
the car is driving. After the step whose interval holds b (the step itself, or the skipped
step), the load is multiplied by ``exp(−duration_min / τ)``; trips ending in the same step apply
in their order. The other hours run as docs/model.md §3, with the backpurge retention of the day's
profile (not of the hours the car was parked). Hot soak and running loss are out of scope.

:func:`trip_step` is the rule for one trip, compiled so that the activity layout
(:mod:`fleetsim.activity`) calls it inside its own compiled loop; :func:`trip_step_effects`
applies it to arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def trip_steps(start_h, end_h):
    """Return the steps of one trip: ``(skip_first, skip_stop, purge_step)`` (:func:`trip_step`)."""
    skip_first = math.ceil(start_h)  # the first step starting at or after a
    skip_stop = max(math.floor(end_h), skip_first)  # steps ending by b
    purge_step = math.ceil(end_h) - 1  # (t − 1, t] holds b for t = ceil(b)
    return skip_first, skip_stop, purge_step


@numba.njit(cache=True, nogil=True)
def retention(duration_min, purge_time_constant_min):
    """Return the share of the load a trip's purge leaves: ``exp(−duration_min / τ)``."""
    return math.exp(-duration_min / purge_time_constant_min)


@numba.njit(cache=True, nogil=True)
def trip_step(start_h, end_h, duration_min, purge_time_constant_min):
    """Return the rule for one trip: ``(skip_first, skip_stop, purge_step, retained)``.

    Step index k is the step from clock hour k to k + 1. Steps ``skip_first <= k < skip_stop``
    lie wholly inside [a, b] and are skipped; ``purge_step`` is the step holding b (−1 for a
    trip ending at hour 0), after which the load is multiplied by ``retained`` =
    ``exp(−duration_min / τ)`` (1 exactly for a 0-minute trip).
    """
    skip_first, skip_stop, purge_step = trip_steps(start_h, end_h)
    return skip_first, skip_stop, purge_step, retention(duration_min, purge_time_constant_min)


#: Whole minutes of the retention table (:func:`retention_table`): a day's.
TABLE_MINUTES = 1441


@numba.njit(cache=True, nogil=True)
def retention_table(purge_time_constant_min, n_minutes):
    """:func:`retention` of 0, 1, … ``n_minutes`` − 1 whole minutes.

    MOVES' sample trips last whole minutes, and a table look-up is several times cheaper than the
    exponential.
    """
    out = np.empty(n_minutes)
    for k in range(n_minutes):
        out[k] = retention(float(k), purge_time_constant_min)
    return out


@numba.njit(cache=True, nogil=True)
def tabled_retention(duration_min, purge_time_constant_min, table):
    """Return :func:`retention`, from ``table`` (:func:`retention_table`) where it can.

    For a whole number of minutes the table holds: the same number, the exponential of the same
    argument.
    """
    k = int(duration_min) if 0.0 <= duration_min < table.shape[0] else -1
    if k >= 0 and k == duration_min:
        return table[k]
    return retention(duration_min, purge_time_constant_min)


@numba.njit(cache=True, nogil=True)
def _apply(start_h, end_h, duration_min, tau, skip_first, skip_stop, purge_step, retained):
    for j in range(start_h.shape[0]):
        skip_first[j], skip_stop[j], purge_step[j], retained[j] = trip_step(
            start_h[j], end_h[j], duration_min[j], tau)


def trip_step_effects(start_h, end_h, duration_min, purge_time_constant_min):
    """:func:`trip_step` over arrays of trips.

    Parameters
    ----------
    start_h, end_h : array_like
        Clock hours a and b of each trip [h], 0 <= a <= b.
    duration_min : array_like
        Trip durations [min] (b − a in minutes).
    purge_time_constant_min : float
        τ of the drive purge [min], > 0.

    Returns
    -------
    skip_first, skip_stop, purge_step : numpy.ndarray of int64
    retained : numpy.ndarray
    """
    a = np.ascontiguousarray(start_h, dtype=float)
    b = np.ascontiguousarray(end_h, dtype=float)
    m = np.ascontiguousarray(duration_min, dtype=float)
    out = (np.empty(len(a), np.int64), np.empty(len(a), np.int64), np.empty(len(a), np.int64),
           np.empty(len(a)))
    _apply(a, b, m, float(purge_time_constant_min), *out)
    return out
