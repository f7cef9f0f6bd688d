"""The average vehicle's X walk, one hour at a time, under each convention (report IV.b; MOVES).

The aggregate method's state X is the equivalent cumulative TVG, a position on the group's
TVG–TVV curve (docs/model.md §6). These scalar functions compiled with Numba are the walk's
rules, stated once; both conventions' paths (:mod:`fleetsim.aggregate.average` and
:mod:`fleetsim.aggregate.moves`), one soak or every soak start at once, call them:

* :func:`capped_purge`: X capped at the average capacity K̄ (vapor past it was vented and is
  never recovered), then a share of it removed: a cooling hour's backpurge, MOVES' overnight
  ``(1 − bp)·min(X, K̄)``, and a drive's purge;
* :func:`x_hour`: fleetsim's convention, a park hour: warming adds the hour's TVG, cooling
  is :func:`capped_purge` by the hour's retained share;
* :func:`moves_x_hour`: MOVES' convention, a park hour: ``X = base + TVG(first hour..H)``
  on the day's cumulative TVG window;
* :data:`TAIL_FACTORS`: MOVES' post-peak tail.
"""

from __future__ import annotations

import numba

_jit = numba.njit(cache=True, nogil=True)

#: Share of the peak hour's TVV that MOVES gives hours peak+1 … peak+4 (MOVES5
#: MultidayTankVaporVentingCalculator.sql, its post-peak tail; docs/model.md §8).
TAIL_FACTORS = (0.02, 0.01, 0.004, 0.0005)


@_jit
def capped_purge(x_g, k_bar_g, kept, removed):
    """Cap X at the average capacity, then keep a share of it.

    ``held = min(X, K̄)``; ``X' = held·kept``; ``removed_g = held·removed``. The two shares
    are passed separately (``kept`` is ``1 − removed`` up to rounding) so that each convention
    rounds as its source writes it: fleetsim's ``held·r`` and ``held·(1 − r)``, MOVES'
    ``(1 − bp)·min(X, K̄)`` and ``bp·min(X, K̄)``.

    Parameters
    ----------
    x_g : float
        X before [g].
    k_bar_g : float
        The average vehicle's capacity K̄ [g].
    kept, removed : float
        Shares of the capped X kept and removed, each in [0, 1].

    Returns
    -------
    x_g, removed_g : float
        X after [g] and the mass removed from it [g].

    References
    ----------
    .. [1] DELTA report, section IV.b; EPA MOVES5 MultidayTankVaporVentingCalculator.sql
       (the overnight cap at averageCanisterCapacity; docs/model.md §8).
    """
    held = min(x_g, k_bar_g)
    return held * kept, held * removed


@_jit
def x_hour(x_g, direction, tvg_g, retained, k_bar_g):
    """Walk X one park hour under fleetsim's convention.

    Parameters
    ----------
    x_g : float
        X before the hour [g].
    direction : int
        1 for a warming hour, −1 for a cooling one, 0 for a flat one.
    tvg_g : float
        The average vehicle's TVG of the hour [g] (used when warming).
    retained : float
        The hour's retained share of the load (used when cooling; docs/model.md §3).
    k_bar_g : float
        The average capacity K̄ [g].

    Returns
    -------
    x_g, tvg_g, backpurge_g : float
        X after the hour [g], the TVG it took [g] and the mass backpurged from X [g].

    References
    ----------
    .. [1] DELTA report, sections III.c and IV.b; docs/model.md §6.
    """
    if direction > 0:
        return x_g + tvg_g, tvg_g, 0.0
    if direction < 0:
        x, purged = capped_purge(x_g, k_bar_g, retained, 1.0 - retained)
        return x, 0.0, purged
    return x_g, 0.0, 0.0


@_jit
def moves_x_hour(base_g, window_g, hour):
    """Walk X one park hour under MOVES' convention.

    ``X(H) = base + TVG(first..H)``, the TVG the hour adds being the window's increase.

    Parameters
    ----------
    base_g : float
        X carried into the day's window [g]: the load at the soak's start, or the overnight
        :func:`capped_purge` of the day before.
    window_g : numpy.ndarray, shape (24,)
        The day's cumulative TVG from the window's first hour to each hour index [g]
        (:func:`fleetsim.aggregate.moves.day_windows`).
    hour : int
        The hour index (MOVES' hourID − 1).

    Returns
    -------
    x_g, tvg_g : float
        X after the hour [g] and the TVG of the hour [g].

    References
    ----------
    .. [1] EPA MOVES5 MultidayTankVaporVentingCalculator.sql (docs/model.md §8).
    """
    return base_g + window_g[hour], window_g[hour] - (window_g[hour - 1] if hour else 0.0)
