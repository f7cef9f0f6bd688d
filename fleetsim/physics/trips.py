"""What a trip does to a parked vehicle's hours (fleetsim issue 10; docs/conventions.md).

A trip occupies clock hours [a, b), a = 24·(day − 1) + start_min/60, b = a + duration_min/60.
A park step (t − 1, t] that lies wholly inside [a, b] is skipped: no TVG, no vent, no backpurge,
the car is driving. After the step whose interval holds b (the step itself, or the skipped
step), the load is multiplied by ``exp(−duration_min / τ)``; trips ending in the same step apply
in their order. The other hours run as MODEL.md §3, with the backpurge retention of the day's
profile (not of the hours the car was parked). Hot soak and running loss are out of scope.
"""

from __future__ import annotations

import numpy as np


def trip_step_effects(start_h, end_h, duration_min, purge_time_constant_min):
    """The park steps a trip skips and the step after which its drive purge applies.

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
    skip_first, skip_stop : numpy.ndarray of int
        Step indices ``skip_first <= k < skip_stop`` are skipped (step index k is the step from
        clock hour k to k + 1; empty when the trip covers no whole step).
    purge_step : numpy.ndarray of int
        Index of the step holding b, after which the load is multiplied by ``retained``
        (−1 for a trip ending at clock hour 0, before any step).
    retained : numpy.ndarray
        ``exp(−duration_min / τ)``: 1 exactly for a 0-minute trip.
    """
    a = np.asarray(start_h, dtype=float)
    b = np.asarray(end_h, dtype=float)
    skip_first = np.ceil(a).astype(np.int64)  # the first step starting at or after a
    skip_stop = np.maximum(np.floor(b).astype(np.int64), skip_first)  # steps ending by b
    purge_step = np.ceil(b).astype(np.int64) - 1  # (t − 1, t] holds b for t = ceil(b)
    retained = np.exp(-np.asarray(duration_min, dtype=float) / purge_time_constant_min)
    return skip_first, skip_stop, purge_step, retained
