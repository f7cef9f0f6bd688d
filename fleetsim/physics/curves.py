"""TVG–TVV curves of vehicles and fleets (DELTA report III.d.i, IV.a, VI)."""

from __future__ import annotations

import numpy as np


def vehicle_curve(tvg_g, effective_capacity_g):
    """Single-vehicle curve ``TVV(X) = max(0, X − f·K)``: zero to the capacity, then slope one.

    Parameters
    ----------
    tvg_g : array_like
        Equivalent cumulative tank vapor generated X [g].
    effective_capacity_g : array_like
        f·K [g].

    Returns
    -------
    numpy.ndarray
        Cumulative tank vapor vented [g].

    References
    ----------
    .. [1] DELTA report, section III.d.i, Figure 2.
    """
    return np.maximum(0.0, np.asarray(tvg_g, dtype=float) - effective_capacity_g)


class WeightedFleetCurve:
    """Weighted average of vehicle curves, ``Σ w·max(0, X − c) / Σ w`` (report IV.a).

    The capacities are sorted once; each evaluation is then a binary search and two cumulative
    sums, so the aggregate method can call it every hour on a fleet of millions.

    Parameters
    ----------
    effective_capacity_g : array_like, shape (n,)
        Each vehicle's f·K [g] (all f = 1 gives the ideal fleet curve of Figure 12).
    weight : array_like, shape (n,)
        Vehicle weights, >= 0, not all 0.

    References
    ----------
    .. [1] DELTA report, section IV.a (Figures 9–10) and V.a (Figure 12).
    """

    def __init__(self, effective_capacity_g, weight):
        cap = np.asarray(effective_capacity_g, dtype=float).ravel()
        w = np.broadcast_to(np.asarray(weight, dtype=float), cap.shape).ravel()
        order = np.argsort(cap, kind="stable")
        self.capacity_sorted_g = cap[order]
        w_sorted = w[order]
        self._cum_w = np.concatenate([[0.0], np.cumsum(w_sorted)])
        self._cum_wc = np.concatenate([[0.0], np.cumsum(w_sorted * self.capacity_sorted_g)])

    def __call__(self, tvg_g):
        x = np.asarray(tvg_g, dtype=float)
        below = np.searchsorted(self.capacity_sorted_g, x, side="left")  # vehicles with c < X
        y = np.maximum(0.0, x * self._cum_w[below] - self._cum_wc[below]) / self._cum_w[-1]
        return float(y) if y.ndim == 0 else y


def weighted_fleet_curve(tvg_g, effective_capacity_g, weight):
    """Fleet-average cumulative TVV [g] at ``tvg_g``: :class:`WeightedFleetCurve` evaluated once.

    Parameters
    ----------
    tvg_g : array_like, shape (m,)
        Equivalent cumulative TVG X [g].
    effective_capacity_g, weight : array_like, shape (n,)
        As :class:`WeightedFleetCurve`.

    References
    ----------
    .. [1] DELTA report, section IV.a.
    """
    return WeightedFleetCurve(effective_capacity_g, weight)(tvg_g)


def normalized_curve(tvg_g, capacity_fraction, average_capacity_g, weight=None):
    """The section VI non-ideal fleet curve.

    Per test i, ``x = TVG / K̄`` and ``y_i = max(0, 1 − f_i / x)``; y is averaged over the tests
    (weighted, if weights are given; the report weights equally) and converted back with the
    group's average capacity: ``TVV = y · TVG``. Algebraically ``mean_i max(0, X − f_i·K̄)``.
    The average is taken through the tests sorted by f: at each x only the tests with
    ``f_i < x`` contribute, ``ȳ(x) = (W(f < x) − Σ_{f < x} w·f / x) / W``, so a fleet of millions
    costs O(n log n) rather than a grid × fleet matrix.

    Parameters
    ----------
    tvg_g : array_like, shape (m,)
        Cumulative TVG [g].
    capacity_fraction : array_like, shape (n,)
        Real-world fraction of rated capacity of each test (may exceed 1).
    average_capacity_g : float
        The group's average theoretical capacity K̄ [g] (Tier 2: 152.8, Enhanced/Tier 1: 134.6,
        pre-enhanced: 72.8).
    weight : array_like, shape (n,), optional
        Test weights; equal by default.

    Returns
    -------
    numpy.ndarray, shape (m,)
        Cumulative TVV [g]; 0 at TVG = 0.

    References
    ----------
    .. [1] DELTA report, sections VI.a–VI.c (Figures 18–25).
    """
    tvg = np.asarray(tvg_g, dtype=float)
    f = np.asarray(capacity_fraction, dtype=float).ravel()
    w = np.ones_like(f) if weight is None else np.broadcast_to(
        np.asarray(weight, dtype=float), f.shape).ravel()
    order = np.argsort(f, kind="stable")
    f_sorted, w_sorted = f[order], w[order]
    cum_w = np.concatenate([[0.0], np.cumsum(w_sorted)])
    cum_wf = np.concatenate([[0.0], np.cumsum(w_sorted * f_sorted)])
    x = tvg / average_capacity_g  # the normalised axis, TVG / theoretical capacity
    below = np.searchsorted(f_sorted, x, side="left")  # tests with f_i < x
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(x > 0, (cum_w[below] - cum_wf[below] / x) / cum_w[-1], 0.0)
    return np.maximum(y, 0.0) * tvg
