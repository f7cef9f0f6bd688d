"""Tank temperature models (docs/model.md §2)."""

from __future__ import annotations

import numpy as np

from fleetsim.errors import check_range

#: MOVES cold-soak gain per quarter-hour step (it overshoots slightly by design).
COLD_SOAK_GAIN = 1.4


def ambient(ambient_f):
    """Tank temperature equal to ambient [°F] (the default model)."""
    return check_range("ambient_f", ambient_f, low=-40.0, high=140.0).copy()


def moves_cold_soak(ambient_f):
    """Hourly tank temperature by MOVES' cold-soak recurrence.

    Ambient is linearly interpolated to quarter hours,
    ``qT[h, s] = T[h] + (s − 1)/4 · (T[h+1] − T[h])`` for s = 1..4, then
    ``Ttank[n+1] = Ttank[n] + 1.4 · (qT[n] − Ttank[n])`` from ``Ttank[0] = qT[0]``; the hourly tank
    temperature is the value at s = 1 of each hour. The last hour has no successor, so its quarter
    hours hold its own value.

    Parameters
    ----------
    ambient_f : array_like, shape (n_hours,)
        Hourly ambient temperature [°F].

    Returns
    -------
    numpy.ndarray, shape (n_hours,)
        Hourly tank temperature [°F].

    References
    ----------
    .. [1] EPA MOVES5, MultidayTankVaporVentingCalculator.sql (cold-soak tank temperature).
    """
    t = check_range("ambient_f", ambient_f, low=-40.0, high=140.0)
    nxt = np.append(t[1:], t[-1])
    steps = np.arange(4) / 4.0
    quarter = (t[:, None] + steps[None, :] * (nxt - t)[:, None]).ravel()
    tank = np.empty_like(quarter)
    tank[0] = quarter[0]
    # A recurrence over quarter hours: inherently sequential, and only len(profile)*4 long.
    for n in range(len(quarter) - 1):
        tank[n + 1] = tank[n] + COLD_SOAK_GAIN * (quarter[n] - tank[n])
    return tank[::4].copy()
