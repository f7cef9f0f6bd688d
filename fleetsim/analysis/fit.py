"""Least-squares fits of the rotated hyperbola to TVG–TVV points (report IV.c; MODEL.md §5).

The report warns that a plain iterative fit is poor below 200 g TVG, so points there weigh more
(:data:`BELOW_200_WEIGHT`), the solver starts from several good guesses (an algebraic conic fit
and the published sets rescaled to the points' capacity) and keeps the best. The hyperbola is
unchanged when all six coefficients are scaled together, so C is held at its starting value.
A fit constrained to asymptotic slope 1 sets ``A = −(B + C)`` (then ``C·1² + B·1 + A = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from fleetsim.params.e77 import AVERAGE_CAPACITY_G
from fleetsim.params.hyperbola_sets import (
    DELTA_ENHANCED_TIER1,
    DELTA_PRE_ENHANCED,
    DELTA_TIER2,
    MOVES_T1,
)
from fleetsim.physics.hyperbola import Hyperbola

BELOW_200_WEIGHT = 6.0
LOW_TVG_LIMIT_G = 200.0
#: Published sets and the average capacity [g] of the curve each was fitted to: starting points.
_SEEDS = ((DELTA_TIER2, AVERAGE_CAPACITY_G["tier2"]),
          (DELTA_ENHANCED_TIER1, AVERAGE_CAPACITY_G["tier1"]),
          (DELTA_PRE_ENHANCED, AVERAGE_CAPACITY_G["pre-enhanced"]),
          (MOVES_T1, 137.5))


@dataclass(frozen=True)
class Score:
    rmse_g: float
    rmse_below_200g: float
    max_abs_err_g: float
    n_points: int
    negative_discriminant: int  # points of the range where the root's argument is negative


@dataclass(frozen=True)
class FitResult:
    hyperbola: Hyperbola
    score: Score
    status: str
    slope_one: bool


def score(curve, tvg_g, tvv_g) -> Score:
    """Error figures of a curve on points: RMSE overall and below 200 g TVG, largest error."""
    x, y = np.asarray(tvg_g, float), np.asarray(tvv_g, float)
    err = np.asarray(curve(x)) - y
    low = x < LOW_TVG_LIMIT_G
    neg = int(np.count_nonzero(curve.negative_discriminant(x))) if hasattr(
        curve, "negative_discriminant") else 0
    return Score(rmse_g=float(np.sqrt(np.mean(err ** 2))),
                 rmse_below_200g=float(np.sqrt(np.mean(err[low] ** 2))) if low.any() else np.nan,
                 max_abs_err_g=float(np.max(np.abs(err))), n_points=len(x),
                 negative_discriminant=neg)


def rescale(h: Hyperbola, factor: float) -> Hyperbola:
    """The same curve stretched by ``factor`` in both x and y: (A, B, C, D·s, E·s, F·s²)."""
    return Hyperbola(h.A, h.B, h.C, h.D * factor, h.E * factor, h.F * factor * factor)


def algebraic_conic(tvg_g, tvv_g) -> Hyperbola | None:
    """Conic through the venting points by total least squares (smallest singular vector)."""
    x, y = np.asarray(tvg_g, float), np.asarray(tvv_g, float)
    keep = y > 0
    if keep.sum() < 6:
        return None
    x, y = x[keep], y[keep]
    scale = max(x.max(), 1.0)
    xs, ys = x / scale, y / scale
    m = np.column_stack([xs * xs, xs * ys, ys * ys, xs, ys, np.ones_like(xs)])
    a, b, c, d, e, f = np.linalg.svd(m, full_matrices=False)[2][-1]
    if abs(c) < 1e-12:
        return None
    if c < 0:
        a, b, c, d, e, f = -a, -b, -c, -d, -e, -f
    try:  # undo the scaling of x and y: D, E carry 1/s, F carries 1/s²
        return Hyperbola(a, b, c, d * scale, e * scale, f * scale * scale)
    except ValueError:
        return None


def _unpack(p, c, slope_one):
    if slope_one:
        b, d, e, f = p
        return Hyperbola(-(b + c), b, c, d, e, f)
    a, b, d, e, f = p
    return Hyperbola(a, b, c, d, e, f)


def _pack(h: Hyperbola, slope_one: bool):
    return np.array([h.B, h.D, h.E, h.F] if slope_one else [h.A, h.B, h.D, h.E, h.F])


def fit_hyperbola(tvg_g, tvv_g, *, slope_one: bool = False, capacity_g: float | None = None,
                  name: str = "fit") -> FitResult:
    """Fit ``y = hyperbola(x)`` to TVG–TVV points.

    Parameters
    ----------
    tvg_g, tvv_g : array_like
        Cumulative TVG and TVV of the curve's points [g].
    slope_one : bool
        Constrain the asymptotic slope to 1 (physically, every gram past saturation vents).
    capacity_g : float, optional
        Average capacity of the fleet behind the points [g]: rescales the published sets into
        starting guesses. Default: the TVG where venting reaches 5 % of TVG.
    name : str
        Label of the result.

    Returns
    -------
    FitResult
        The best hyperbola, its :class:`Score` and a status: ``ok``, or
        ``negative-discriminant: …`` when the root's argument is negative at some fitted points
        (those points use 0 under the root), or ``not-converged``.

    References
    ----------
    .. [1] DELTA report, section IV.c (the fitting caveat below 200 g TVG).
    """
    x, y = np.asarray(tvg_g, float), np.asarray(tvv_g, float)
    if len(x) < 6:
        raise ValueError(f"fit_hyperbola: need at least 6 points, got {len(x)}")
    weight = np.where(x < LOW_TVG_LIMIT_G, BELOW_200_WEIGHT, 1.0)
    if capacity_g is None:
        venting = np.flatnonzero(y > 0.05 * np.maximum(x, 1e-9))
        capacity_g = float(x[venting[0]]) if len(venting) else float(x.max())
    starts = [rescale(h, capacity_g / k) for h, k in _SEEDS]
    conic = algebraic_conic(x, y)
    if conic is not None:
        starts.append(conic)
    y_scale = max(float(np.abs(y).max()), 1.0)

    best = None
    for start in starts:
        c = start.C

        def residuals(p, c=c):
            try:
                h = _unpack(p, c, slope_one)
            except ValueError:
                return np.full(2 * len(x), 1e6)
            disc = h.discriminant(x)
            # Penalise a negative discriminant: there the root is clamped and the fit is flat.
            penalty = np.sqrt(np.maximum(-disc, 0.0)) / (2 * abs(c))
            return np.concatenate([weight * (h(x) - y), penalty]) / y_scale

        if slope_one:
            start = Hyperbola(-(start.B + start.C), start.B, start.C, start.D, start.E, start.F)
        try:
            sol = least_squares(residuals, _pack(start, slope_one), method="trf",
                                x_scale="jac", max_nfev=4000)
        except (ValueError, FloatingPointError):
            continue
        if not np.all(np.isfinite(sol.x)):
            continue
        cost = float(np.sum(sol.fun ** 2))
        if best is None or cost < best[0]:
            best = (cost, _unpack(sol.x, c, slope_one), sol.success)
    if best is None:
        raise ValueError("fit_hyperbola: no starting point converged")
    _, h, success = best
    h = Hyperbola(*h.coefficients, name=name, source="fleetsim least-squares fit")
    s = score(h, x, y)
    status = "ok" if success else "not-converged"
    if s.negative_discriminant:
        bad = x[h.negative_discriminant(x)]
        status = (f"negative-discriminant: {s.negative_discriminant} of {len(x)} points "
                  f"in [{bad.min():.1f}, {bad.max():.1f}] g")
    return FitResult(h, s, status, slope_one)
