"""Least-squares fits of the rotated hyperbola to TVG–TVV points (report IV.c; MODEL.md §5).

The report warns that a plain iterative fit is poor below 200 g TVG, so points there weigh more
(:data:`BELOW_200_WEIGHT`), the solver starts from several good guesses (an algebraic conic fit
and the published sets rescaled to the points' capacity) and keeps the best. The hyperbola is
unchanged when all six coefficients are scaled together, so C is held at its starting value.
A fit constrained to asymptotic slope 1 sets ``A = −(B + C)`` (then ``C·1² + B·1 + A = 0``).
The solver is given the residuals' Jacobian in closed form (:class:`Objective`), not finite
differences: the same minima, in 15–38 % less time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from fleetsim.aggregate import warming_steps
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


#: Weight of the daily-increment residuals against the curve's (see :class:`PathTarget`).
DAILY_WEIGHT = 0.1
#: A day's TVV is "right" within 10 % or 0.05 g, whichever is larger (issue 9's criterion).
DAILY_TOLERANCE_SHARE, DAILY_TOLERANCE_G = 0.10, 0.05


class PathTarget:
    """Where MOVES will use a curve: the aggregate's own X path, and the daily TVV that the
    curve the points come from gives along it.

    A curve handed to MOVES is only as good as its daily increments along that path, so fits
    are scored (and fitted) on them as well as on the curve's points. The path's warming steps
    and MOVES' tail hours are laid out once, so a fit's residuals cost one curve evaluation.
    """

    def __init__(self, states: dict, step_day: np.ndarray, n_days: int, daily_target_g):
        self.states, self.step_day, self.n_days = states, np.asarray(step_day), n_days
        self.daily_target_g = np.asarray(daily_target_g, dtype=float)
        warming = warming_steps(states)
        steps = np.flatnonzero(warming)
        self.x = np.concatenate([states["x_start_g"][steps], states["load_g"][steps]])
        self.day = self.step_day[steps]
        position = np.full(len(warming), -1)
        position[steps] = np.arange(len(steps))
        tail_of = states.get("tail_of", np.full(len(warming), -1))
        tails = np.flatnonzero((tail_of >= 0) & (position[np.maximum(tail_of, 0)] >= 0))
        # A tail hour replaces its own TVV by a share of the peak hour's (MOVES' rule).
        self.tail_source = position[tail_of[tails]]
        self.tail_own = position[tails]
        self.tail_factor = states["tail_factor"][tails] if len(tails) else np.zeros(0)
        self.tail_day = self.step_day[tails]

    def daily_from(self, values_at_x: np.ndarray) -> np.ndarray:
        """Daily TVV [g] given the curve's values at :attr:`x` (start points, then ends)."""
        m = len(self.day)
        return self._by_day(np.maximum(0.0, values_at_x[m:] - values_at_x[:m]))

    def daily_jacobian(self, values_at_x: np.ndarray, d_values: np.ndarray) -> np.ndarray:
        """Derivatives of :meth:`daily_from` [g per unit]: one column per column of
        ``d_values``, the derivatives of ``values_at_x`` (rows as in :attr:`x`). A step whose
        TVV is clamped at 0 contributes nothing, as in the function itself."""
        m = len(self.day)
        rising = (values_at_x[m:] - values_at_x[:m]) > 0.0
        d_tvv = (d_values[m:] - d_values[:m]) * rising[:, None]
        return np.column_stack([self._by_day(d_tvv[:, j]) for j in range(d_tvv.shape[1])])

    def _by_day(self, tvv: np.ndarray) -> np.ndarray:
        """Each warming step's TVV (or its derivative: the map is linear) summed by day, a tail
        hour taking its share of the peak hour's instead of its own."""
        out = np.bincount(self.day, weights=tvv, minlength=self.n_days)
        if len(self.tail_day):
            own = np.where(self.tail_own >= 0, tvv[np.maximum(self.tail_own, 0)], 0.0)
            out += np.bincount(self.tail_day, weights=self.tail_factor * tvv[self.tail_source]
                               - own, minlength=self.n_days)
        return out

    def daily(self, curve) -> np.ndarray:
        return self.daily_from(np.asarray(curve(self.x), dtype=float))

    def tolerance_g(self) -> np.ndarray:
        return np.maximum(DAILY_TOLERANCE_G, DAILY_TOLERANCE_SHARE * np.abs(self.daily_target_g))


@dataclass(frozen=True)
class Score:
    rmse_g: float
    rmse_below_200g: float
    max_abs_err_g: float
    n_points: int
    negative_discriminant: int  # points of the range where the root's argument is negative
    max_daily_err_g: float = float("nan")  # worst |daily TVV − target| along the path
    max_daily_rel_err: float = float("nan")  # the same over the target, days with >= 0.05 g


@dataclass(frozen=True)
class FitResult:
    hyperbola: Hyperbola
    score: Score
    status: str
    slope_one: bool


def score(curve, tvg_g, tvv_g, path: PathTarget | None = None) -> Score:
    """Error figures of a curve on points: RMSE overall and below 200 g TVG, largest error,
    and, given the aggregate's path, the worst error of its daily TVV along it."""
    x, y = np.asarray(tvg_g, float), np.asarray(tvv_g, float)
    err = np.asarray(curve(x)) - y
    low = x < LOW_TVG_LIMIT_G
    neg = int(np.count_nonzero(curve.negative_discriminant(x))) if hasattr(
        curve, "negative_discriminant") else 0
    daily_abs = daily_rel = float("nan")
    if path is not None:
        diff = np.abs(path.daily(curve) - path.daily_target_g)
        daily_abs = float(diff.max()) if len(diff) else float("nan")
        big = path.daily_target_g >= DAILY_TOLERANCE_G
        daily_rel = float((diff[big] / path.daily_target_g[big]).max()) if big.any() else np.nan
    return Score(rmse_g=float(np.sqrt(np.mean(err ** 2))),
                 rmse_below_200g=float(np.sqrt(np.mean(err[low] ** 2))) if low.any() else np.nan,
                 max_abs_err_g=float(np.max(np.abs(err))), n_points=len(x),
                 negative_discriminant=neg, max_daily_err_g=daily_abs,
                 max_daily_rel_err=daily_rel)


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


def _coefficients(p, c, slope_one):
    """(A, B, D, E, F) of a parameter vector (C is held; see the module docstring)."""
    if slope_one:
        b, d, e, f = p
        return -(b + c), b, d, e, f
    return tuple(p)


def _unpack(p, c, slope_one):
    if slope_one:
        b, d, e, f = p
        return Hyperbola(-(b + c), b, c, d, e, f)
    a, b, d, e, f = p
    return Hyperbola(a, b, c, d, e, f)


def _pack(h: Hyperbola, slope_one: bool):
    return np.array([h.B, h.D, h.E, h.F] if slope_one else [h.A, h.B, h.D, h.E, h.F])


class Objective:
    """What :func:`fit_hyperbola` minimises from one start, and its Jacobian.

    Residuals, in order: the points' errors (weighted :data:`BELOW_200_WEIGHT` below 200 g,
    over the largest TVV); a penalty where the root's argument is negative (there the curve is
    clamped and flat); with a ``path``, each day's TVV error along it in units of its tolerance,
    times :data:`DAILY_WEIGHT`. The parameters are (A, B, D, E, F), or (B, D, E, F) with
    ``slope_one`` (A = −(B + C)); C is held (the conic is unchanged by scaling all six).
    """

    def __init__(self, tvg_g, tvv_g, c: float, slope_one: bool,
                 path: PathTarget | None = None):
        self.x, self.y = np.asarray(tvg_g, float), np.asarray(tvv_g, float)
        self.c, self.slope_one, self.path = float(c), slope_one, path
        self.weight = np.where(self.x < LOW_TVG_LIMIT_G, BELOW_200_WEIGHT, 1.0)
        self.y_scale = max(float(np.abs(self.y).max()), 1.0)
        # The curve at the points and along the path: one evaluation for every residual.
        self.points = self.x if path is None else np.concatenate([self.x, path.x])
        self.tolerance = None if path is None else path.tolerance_g()

    def _curve(self, p):
        a, b, d, e, f = _coefficients(p, self.c, self.slope_one)
        x, c = self.points, self.c
        bxe = b * x + e
        disc = bxe * bxe - 4.0 * c * (a * x * x + d * x + f)
        raw = (-bxe + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * c)
        return bxe, disc, raw, np.maximum(raw, 0.0)

    def residuals(self, p) -> np.ndarray:
        n, path = len(self.x), self.path
        _, disc, _, values = self._curve(p)
        penalty = np.sqrt(np.maximum(-disc[:n], 0.0)) / (2 * abs(self.c))
        parts = [self.weight * (values[:n] - self.y) / self.y_scale, penalty / self.y_scale]
        if path is not None:
            daily = path.daily_from(values[n:])
            parts.append(DAILY_WEIGHT * (daily - path.daily_target_g) / self.tolerance)
        out = np.concatenate(parts)
        return out if np.all(np.isfinite(out)) else np.full(len(out), 1e6)

    def jacobian(self, p) -> np.ndarray:
        """d residuals / d p from the root's derivatives: one evaluation, where a finite
        difference costs one per parameter.
        Where the root, the value or a day's TVV is clamped, its derivative is 0, as the
        function is flat there."""
        n, path, c, x = len(self.x), self.path, self.c, self.points
        bxe, disc, raw, values = self._curve(p)
        positive, negative = disc > 0.0, disc[:n] < 0.0
        # d disc / d(A, B, D, E, F); d raw = (−d bxe + d disc / (2 √disc)) / (2C).
        d_disc = np.column_stack([-4.0 * c * x * x, 2.0 * bxe * x, -4.0 * c * x, 2.0 * bxe,
                                  np.full_like(x, -4.0 * c)])
        d_bxe = np.zeros_like(d_disc)
        d_bxe[:, 1], d_bxe[:, 3] = x, 1.0
        half_inv_root = np.zeros_like(x)
        half_inv_root[positive] = 0.5 / np.sqrt(disc[positive])
        d_values = (-d_bxe + d_disc * half_inv_root[:, None]) / (2.0 * c) * (raw > 0.0)[:, None]
        # penalty = √(−disc) / (2|C|): d penalty = −d disc / (2 √(−disc)) / (2|C|).
        d_root_neg = np.zeros(n)
        d_root_neg[negative] = -0.5 / np.sqrt(-disc[:n][negative])
        d_penalty = d_disc[:n] * (d_root_neg / (2 * abs(c)))[:, None]
        parts = [d_values[:n] * (self.weight / self.y_scale)[:, None], d_penalty / self.y_scale]
        if path is not None:
            parts.append(path.daily_jacobian(values[n:], d_values[n:])
                         * (DAILY_WEIGHT / self.tolerance)[:, None])
        out = np.concatenate(parts)
        if self.slope_one:  # A = −(B + C): d/dB gains −d/dA; the parameters are (B, D, E, F)
            out = np.column_stack([out[:, 1] - out[:, 0], out[:, 2:]])
        # Where the residuals are the constant 1e6 (a non-finite curve), so is the function.
        return out if np.all(np.isfinite(out)) else np.zeros_like(out)


def fit_hyperbola(tvg_g, tvv_g, *, slope_one: bool = False, capacity_g: float | None = None,
                  name: str = "fit", path: PathTarget | None = None,
                  starts: list[Hyperbola] | None = None, max_nfev: int = 4000) -> FitResult:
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
    path : PathTarget, optional
        The aggregate's X path and the daily TVV the points' curve gives along it: each day's
        error, in units of its tolerance (10 % or 0.05 g), joins the residuals with weight
        :data:`DAILY_WEIGHT`, so the fit holds where MOVES walks the curve.
    starts : list of Hyperbola, optional
        Starting points instead of the published sets and the conic (the bootstrap refits from
        the point fit).
    max_nfev : int
        Function evaluations per start.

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
    if capacity_g is None:
        venting = np.flatnonzero(y > 0.05 * np.maximum(x, 1e-9))
        capacity_g = float(x[venting[0]]) if len(venting) else float(x.max())
    if starts is None:
        starts = [rescale(h, capacity_g / k) for h, k in _SEEDS]
        conic = algebraic_conic(x, y)
        if conic is not None:
            starts.append(conic)

    def solve(start: Hyperbola, with_path: bool, nfev: int):
        """Least squares from one start: (cost, hyperbola, success), or None."""
        if slope_one:
            start = Hyperbola(-(start.B + start.C), start.B, start.C, start.D, start.E, start.F)
        problem = Objective(x, y, start.C, slope_one, path if with_path else None)
        try:
            sol = least_squares(problem.residuals, _pack(start, slope_one),
                                jac=problem.jacobian, method="trf", x_scale="jac",
                                max_nfev=nfev)
            h = _unpack(sol.x, start.C, slope_one)
        except (ValueError, FloatingPointError):  # FleetsimInputError is a ValueError too
            return None
        return float(np.sum(sol.fun ** 2)), h, sol.success

    # Every start on the points; then the best, refined on the points and the daily path.
    best = None
    for start in starts:
        found = solve(start, False, max_nfev)
        if found is not None and (best is None or found[0] < best[0]):
            best = found
    if best is not None and path is not None:
        refined = solve(best[1], True, max_nfev)
        best = refined if refined is not None else best
    if best is None:
        raise ValueError("fit_hyperbola: no starting point converged")
    _, h, success = best
    h = Hyperbola(*h.coefficients, name=name, source="fleetsim least-squares fit")
    s = score(h, x, y, path)
    status = "ok" if success else "not-converged"
    if s.negative_discriminant:
        bad = x[h.negative_discriminant(x)]
        status = (f"negative-discriminant: {s.negative_discriminant} of {len(x)} points "
                  f"in [{bad.min():.1f}, {bad.max():.1f}] g")
    return FitResult(h, s, status, slope_one)
