"""TVG–TVV curves of vehicles and fleets (DELTA report III.d.i, IV.a, VI)."""

from __future__ import annotations

import numba
import numpy as np


def normalized_tvg(tvg_g, average_capacity_g):
    """Return the section VI abscissa ``x = TVG / K̄``.

    +inf where K̄ = 0 and TVG > 0 (a fleet without canisters, MOVES' model years 1950–1970: every
    vehicle is past its knee, so the normalized curve is TVV = TVG), 0 where TVG = 0.

    Parameters
    ----------
    tvg_g : array_like
        Equivalent cumulative tank vapor generated X [g].
    average_capacity_g : float
        The fleet's average theoretical capacity K̄ [g], >= 0.

    Returns
    -------
    numpy.ndarray

    References
    ----------
    .. [1] DELTA report, section VI.a (Figures 18–19).
    """
    tvg = np.asarray(tvg_g, dtype=float)
    if average_capacity_g > 0:
        return tvg / average_capacity_g
    return np.where(tvg > 0, np.inf, 0.0)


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


#: Batches of at least this many items take the compiled pass, faster from a few thousand
#: items on (benchmarks/README.md); smaller ones NumPy's ``searchsorted`` and ``bincount``,
#: which give the same sums without loading Numba's compiler into runs that compile nothing
#: else (the agents stepper's small fleets, whose first compiled call would cost more).
COMPILED_ITEMS = 1 << 12


def threshold_sums(points, thresholds, weight):
    """For each point p: ``Σ w`` and ``Σ w·t`` over the items whose threshold ``t < p``.

    The work behind both fleet curves: one binary search per item into the (few) sorted points
    and two weighted bin counts, so a fleet of millions costs O(n log m) and the sums of several
    batches of vehicles simply add up.

    Parameters
    ----------
    points : array_like, shape (m,)
        Where the curve is wanted (any order).
    thresholds, weight : array_like, shape (n,)
        Each item's threshold (a capacity, or a capacity fraction) and weight.

    Returns
    -------
    w_below, wt_below : numpy.ndarray, shape (m,)
    """
    p = np.asarray(points, dtype=float).ravel()
    t = np.ascontiguousarray(thresholds, dtype=float).ravel()
    w = np.ascontiguousarray(np.broadcast_to(np.asarray(weight, dtype=float), t.shape)).ravel()
    order = np.argsort(p, kind="stable")
    sorted_points = np.ascontiguousarray(p[order])
    if len(t) >= COMPILED_ITEMS and np.isfinite(sorted_points).all():  # (NumPy sorts NaN last)
        w_bins, wt_bins = np.zeros(len(p) + 1), np.zeros(len(p) + 1)
        _bin_by_first_point_above(sorted_points, t, w, w_bins, wt_bins)
    else:  # the same sums, item by item in order
        first = np.searchsorted(sorted_points, t, side="right")
        w_bins = np.bincount(first, weights=w, minlength=len(p) + 1)
        wt_bins = np.bincount(first, weights=w * t, minlength=len(p) + 1)
    w_below, wt_below = np.empty_like(p), np.empty_like(p)
    w_below[order] = np.cumsum(w_bins[: len(p)])
    wt_below[order] = np.cumsum(wt_bins[: len(p)])
    return w_below, wt_below


#: Cells per sorted point of the lookup grid of :func:`_bin_by_first_point_above`.
_CELLS_PER_POINT = 8


@numba.njit(cache=True, nogil=True)
def _bin_by_first_point_above(sorted_points, thresholds, weight, w_bins, wt_bins):
    """Add each item's w and w·t to the bin of the first sorted point above its threshold.

    An item counts for every point after it: NumPy's ``searchsorted(side="right")`` and two
    ``bincount``, in one pass, the same sums (item by item, in order).

    The first point above t is found from a uniform grid of cells over the points: each cell
    knows how many points lie at or below the lower edge of the cell before it, and a short
    scan forward from there ends at the answer. That start is never past the answer (checked:
    where rounding could put it past, the item is bisected instead), so the index, and every
    sum, is exactly the bisection's, in a fraction of its time (benchmarks/README.md).
    """
    m = sorted_points.shape[0]
    n_cells = max(1, _CELLS_PER_POINT * m)
    lo = sorted_points[0] if m else 0.0
    width = (sorted_points[m - 1] - lo) / n_cells if m else 0.0
    inv = 1.0 / width if width > 0.0 else 0.0
    start = np.empty(n_cells, dtype=np.int64)
    j = 0
    for c in range(n_cells):  # points at or below the lower edge of cell c − 1
        edge = lo + (c - 1) * width
        while j < m and sorted_points[j] <= edge:
            j += 1
        start[c] = j
    for i in range(thresholds.shape[0]):
        t = thresholds[i]
        if t != t:  # NaN: above every point, as NumPy sorts it
            j = m
        else:
            x = (t - lo) * inv
            c = 0 if not x > 0.0 else (n_cells - 1 if x >= n_cells else int(x))
            j = start[c]
            if j > 0 and sorted_points[j - 1] > t:  # rounding put the start past t: bisect
                lo_j, hi_j = 0, m
                while lo_j < hi_j:
                    mid = (lo_j + hi_j) >> 1
                    if t < sorted_points[mid]:
                        hi_j = mid
                    else:
                        lo_j = mid + 1
                j = lo_j
            while j < m and sorted_points[j] <= t:
                j += 1
        w_bins[j] += weight[i]
        wt_bins[j] += weight[i] * t


def weighted_curve_from_sums(tvg_g, w_below, wc_below, weight_total):
    """``Σ w·max(0, X − c) / Σ w`` from :func:`threshold_sums` of the capacities c."""
    x = np.asarray(tvg_g, dtype=float)
    return np.maximum(0.0, x * w_below - wc_below) / weight_total


def normalized_curve_from_sums(tvg_g, w_below, wf_below, weight_total, average_capacity_g):
    """Return the section VI average of ``y_i = max(0, 1 − f_i/x)`` as TVV [g].

    From :func:`threshold_sums` of the fractions f at ``x = TVG / K̄``, converted back:
    ``TVV = ȳ · TVG``.
    """
    tvg = np.asarray(tvg_g, dtype=float)
    x = normalized_tvg(tvg, average_capacity_g)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(x > 0, (w_below - wf_below / x) / weight_total, 0.0)
    return np.maximum(y, 0.0) * tvg


def weighted_fleet_curve(tvg_g, effective_capacity_g, weight):
    """Weighted average of vehicle curves, ``Σ w·max(0, X − c) / Σ w`` (report IV.a).

    Parameters
    ----------
    tvg_g : array_like, shape (m,)
        Equivalent cumulative TVG X at which to evaluate [g].
    effective_capacity_g : array_like, shape (n,)
        Each vehicle's f·K [g] (all f = 1 gives the ideal fleet curve of Figure 12).
    weight : array_like, shape (n,)
        Vehicle weights, >= 0, not all 0.

    Returns
    -------
    numpy.ndarray, shape (m,)
        Fleet-average cumulative TVV [g].

    References
    ----------
    .. [1] DELTA report, section IV.a (Figures 9–10) and V.a (Figure 12).
    """
    x = np.asarray(tvg_g, dtype=float)
    w = np.broadcast_to(np.asarray(weight, dtype=float),
                        np.shape(effective_capacity_g))
    w_below, wc_below = threshold_sums(x, effective_capacity_g, w)
    return weighted_curve_from_sums(x.ravel(), w_below, wc_below, float(np.sum(w))).reshape(
        x.shape)


def normalized_curve(tvg_g, capacity_fraction, average_capacity_g, weight=None):
    """Return the section VI non-ideal fleet curve.

    Per test i, ``x = TVG / K̄`` and ``y_i = max(0, 1 − f_i / x)``; y is averaged over the tests
    (weighted, if weights are given; the report weights equally) and converted back with the
    group's average capacity: ``TVV = y · TVG``. Algebraically ``mean_i max(0, X − f_i·K̄)``.
    At each x only the tests with ``f_i < x`` contribute,
    ``ȳ(x) = (W(f < x) − Σ_{f < x} w·f / x) / W`` (see :func:`threshold_sums`).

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
        np.asarray(weight, dtype=float), f.shape)
    w_below, wf_below = threshold_sums(normalized_tvg(tvg.ravel(), average_capacity_g), f, w)
    return normalized_curve_from_sums(tvg.ravel(), w_below, wf_below, float(np.sum(w)),
                                      average_capacity_g).reshape(tvg.shape)


class TabulatedCurve:
    """A curve known exactly at a set of points (a streamed fleet curve), callable there only."""

    def __init__(self, points, values):
        p = np.asarray(points, dtype=float).ravel()
        order = np.argsort(p, kind="stable")
        self.points, self.values = p[order], np.asarray(values, dtype=float).ravel()[order]

    def __call__(self, tvg_g):
        """Return the tabulated TVV [g] at ``tvg_g`` [g]; ValueError at any other X."""
        x = np.asarray(tvg_g, dtype=float)
        i = np.minimum(np.searchsorted(self.points, x), len(self.points) - 1)
        if not np.all(self.points[i] == x):
            raise ValueError("TabulatedCurve: evaluated where it was not tabulated")
        y = self.values[i]
        return float(y) if y.ndim == 0 else y
