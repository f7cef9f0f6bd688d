"""Least-squares fits of the rotated hyperbola to TVG–TVV points (report IV.c; docs/model.md §5).

The report warns that a plain iterative fit is poor below 200 g TVG, so points there weigh more
(:data:`BELOW_200_WEIGHT`), the solver starts from several good guesses (an algebraic conic fit
and the published sets rescaled to the points' capacity) and keeps the best.

* **C is fixed before fitting.** The hyperbola is unchanged when all six coefficients are scaled
  together, so a free C would let the same curve come out as different numbers on different
  machines. C is the group's published set's where it names one, else :data:`DEFAULT_C` (MOVES
  T1's 1.15); every start is rescaled to that C and the other five are fitted. A fit
  constrained to asymptotic slope 1 sets ``A = −(B + C)`` (then ``C·1² + B·1 + A = 0``).
* **Fits are physical.** Cumulative TVV can neither fall nor rise faster than cumulative TVG.
  Over X from 0 to :data:`PHYSICAL_SPAN` times the largest TVG of the points, a fit must start
  at 0 (within :data:`START_TOLERANCE_G`), never decrease and never rise faster than X (slope
  ≤ 1, the asymptote's too). The constraint is part of the fit's residuals
  (:class:`Objective`), weighted up until it holds (:func:`physical_check` is the test).

The solver is given the residuals' Jacobian in closed form (:class:`Objective`), not finite
differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from fleetsim.aggregate import warming_steps
from fleetsim.analysis import fit_kernels
from fleetsim.params.e77 import AVERAGE_CAPACITY_G
from fleetsim.params.moves_defaults import AVERAGE_CANISTER_CAPACITY_G as MOVES_AVERAGE_CAPACITY_G
from fleetsim.physics.hyperbola import Hyperbola
from fleetsim.physics.published import (
    DELTA_ENHANCED_TIER1,
    DELTA_PRE_ENHANCED,
    DELTA_TIER2,
    MOVES_T1,
)

BELOW_200_WEIGHT = 6.0
LOW_TVG_LIMIT_G = 200.0
#: C of fits whose group names no published set with one: MOVES T1's (docs/model.md §5).
DEFAULT_C = 1.15
#: The physical constraint holds over X from 0 to this many times the points' largest TVG.
PHYSICAL_SPAN = 3.0
#: Points of the grid the constraint is checked on, and fitted with.
PHYSICAL_POINTS, FIT_GRID_POINTS = 601, 201
#: Levenberg–Marquardt steps every start gets (all at once, :func:`screen`) before the best
#: one is solved to convergence.
SCREEN_STEPS = 15
#: A physical curve starts at 0 within this [g]; the fit aims a little inside it.
START_TOLERANCE_G = 0.05
#: Weight of the constraint's residuals, raised tenfold (at most :data:`PENALTY_STEPS` times)
#: until a fit holds it.
PENALTY_WEIGHT, PENALTY_STEPS = 1e3, 4
#: Tolerances of :func:`physical_check`: rounding, not shape [g per step, g/g].
FALL_TOLERANCE_G, SLOPE_TOLERANCE = 1e-9, 1e-9
#: Published sets and the average capacity [g] of the curve each was fitted to: starting points.
_SEEDS = ((DELTA_TIER2, AVERAGE_CAPACITY_G["tier2"]),
          (DELTA_ENHANCED_TIER1, AVERAGE_CAPACITY_G["tier1"]),
          (DELTA_PRE_ENHANCED, AVERAGE_CAPACITY_G["pre-enhanced"]),
          (MOVES_T1, MOVES_AVERAGE_CAPACITY_G["2010+"]))


#: Weight of the daily-increment residuals against the curve's (see :class:`PathTarget`),
#: raised tenfold at most :data:`DAILY_STEPS` times where a physical fit misses a day.
DAILY_WEIGHT, DAILY_STEPS = 0.1, 2
#: A day's TVV is "right" within 10 % or 0.05 g, whichever is larger (issue 9's criterion).
DAILY_TOLERANCE_SHARE, DAILY_TOLERANCE_G = 0.10, 0.05


class PathTarget:
    """Where MOVES will use a curve.

    The aggregate's own X path, and the daily TVV that the curve the points come from gives along
    it.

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
        # Each warming step's TVV summed by day, a tail hour taking its share of the peak
        # hour's instead of its own (MOVES' rule): a linear map, laid out once as a matrix
        # (days × warming steps) so that a stack of curves costs one product.
        by_day = np.zeros((n_days, len(steps)))
        np.add.at(by_day, (self.day, np.arange(len(steps))), 1.0)
        if len(tails):
            source, own, day = position[tail_of[tails]], position[tails], self.step_day[tails]
            np.add.at(by_day, (day, source), states["tail_factor"][tails])
            np.add.at(by_day, (day[own >= 0], own[own >= 0]), -1.0)
        self.by_day = by_day

    def daily_from(self, values_at_x: np.ndarray) -> np.ndarray:
        """Return the daily TVV [g] given the curve's values at :attr:`x`.

        Start points, then ends, on the last axis, so a stack of curves gives a stack of days.
        """
        m = len(self.day)
        return np.maximum(0.0, values_at_x[..., m:] - values_at_x[..., :m]) @ self.by_day.T

    def daily(self, curve) -> np.ndarray:
        """Return the daily TVV [g] of ``curve`` along the path."""
        return self.daily_from(np.asarray(curve(self.x), dtype=float))

    def tolerance_g(self) -> np.ndarray:
        """Return each day's tolerance [g]: the larger of the absolute and relative bounds."""
        return np.maximum(DAILY_TOLERANCE_G, DAILY_TOLERANCE_SHARE * np.abs(self.daily_target_g))


@dataclass(frozen=True)
class Score:
    """Error figures of a curve on points [g] (:func:`score`)."""

    rmse_g: float
    rmse_below_200g: float
    max_abs_err_g: float
    n_points: int
    negative_discriminant: int  # points of the range where the root's argument is negative
    max_daily_err_g: float = float("nan")  # worst |daily TVV − target| along the path
    max_daily_rel_err: float = float("nan")  # the same over the target, days with >= 0.05 g


@dataclass(frozen=True)
class FitResult:
    """A fitted hyperbola with its score, solver status and physical checks."""

    hyperbola: Hyperbola
    score: Score
    status: str
    slope_one: bool
    physical: Physical | None = None


def score(curve, tvg_g, tvv_g, path: PathTarget | None = None) -> Score:
    """Error figures of a curve on points.

    RMSE overall and below 200 g TVG, largest error, and, given the aggregate's path, the worst
    error of its daily TVV along it.
    """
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


@dataclass(frozen=True)
class Physical:
    """What a curve does over X from 0 to ``x_max_g``.

    Its value at 0, its least and largest slope between neighbouring points of a fine grid, and its
    asymptotic slope.
    """

    tvv_at_0_g: float
    min_slope: float
    max_slope: float
    asymptotic_slope: float
    x_max_g: float
    #: The least of the root's argument over the range (exact: it is a quadratic in X); below
    #: 0 the root vanishes somewhere and the curve meets it with a vertical tangent, a rise
    #: faster than X that a grid can step over. NaN for a curve that is no hyperbola.
    min_discriminant: float = float("nan")

    @property
    def ok(self) -> bool:
        """Starts at 0, never decreases, never rises faster than X (the asymptote included).

        And its root is real over the whole range.
        """
        return bool(self.tvv_at_0_g <= START_TOLERANCE_G and self.min_slope >= -SLOPE_TOLERANCE
                    and self.max_slope <= 1.0 + SLOPE_TOLERANCE
                    and not self.asymptotic_slope > 1.0 + SLOPE_TOLERANCE
                    and not self.min_discriminant < 0.0)

    def describe(self) -> str:
        """Return the checks in one line, for a warning."""
        return (f"TVV(0) = {self.tvv_at_0_g:.3g} g, slope {self.min_slope:.3g}…"
                f"{self.max_slope:.3g} over 0–{self.x_max_g:.0f} g, asymptote "
                f"{self.asymptotic_slope:.3g}")


def physical_grid(x_max_g: float) -> np.ndarray:
    """Return the X grid [g] the physical constraint is fitted and checked on: 0 to ``x_max_g``."""
    return np.linspace(0.0, float(x_max_g), PHYSICAL_POINTS)


def physical_check(curve, x_max_g: float) -> Physical:
    """:class:`Physical` of ``curve`` over 0…``x_max_g`` (slopes from neighbouring points)."""
    x = physical_grid(x_max_g)
    y = np.asarray(curve(x), dtype=float)
    slopes = np.diff(y) / np.diff(x)
    lowest = np.nan
    if isinstance(curve, Hyperbola):
        lowest = float(lowest_discriminant(*curve.coefficients, float(x_max_g))[1])
    return Physical(float(y[0]), float(slopes.min()), float(slopes.max()),
                    float(getattr(curve, "slope", np.nan)), float(x_max_g), lowest)


def lowest_discriminant(a, b, c, d, e, f, x_max_g: float):
    """Where over 0…``x_max_g`` the root's argument (B·x + E)² − 4C(A·x² + D·x + F).

    A quadratic α·x² + β·x + γ, is least, and its value there: (x*, q*), elementwise over the
    coefficients' arrays. The vertex where it lies inside and the parabola opens upwards, else the
    lower end (:func:`fleetsim.analysis.fit_kernels.lowest_root_argument`, which the fits' residuals
    use).
    """
    return _LOWEST(a, b, c, d, e, f, float(x_max_g))


_LOWEST = np.vectorize(fit_kernels.lowest_root_argument, otypes=[float, float])


def fixed_c(published) -> float:
    """Return the C a group's fits hold: its published set's, else :data:`DEFAULT_C` (MOVES T1's).

    A blend of sets (MOVES' 1996–98 curves) has no one C, so it takes the default too.
    """
    return published.C if isinstance(published, Hyperbola) else DEFAULT_C


def with_c(h: Hyperbola, c: float) -> Hyperbola:
    """Return the same curve with its six coefficients scaled so that C = ``c``."""
    k = c / h.C
    return Hyperbola(*(v * k for v in h.coefficients), name=h.name, source=h.source)


def smooth_knee(x0_g: float) -> Hyperbola:
    """Return a physical start.

    ``y·(y − (x − x0)) = k``, 0.03 g at X = 0, slope rising from 0 to 1 through the knee at ``x0_g``
    (A = 0, B = −1, C = 1, D = 0, E = x0, F = −k; k = 0.03·x0).
    """
    x0 = max(float(x0_g), 1.0)
    return Hyperbola(0.0, -1.0, 1.0, 0.0, x0, -0.03 * x0)


def rescale(h: Hyperbola, factor: float) -> Hyperbola:
    """Return the same curve stretched by ``factor`` in both x and y: (A, B, C, D·s, E·s, F·s²)."""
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
    """Return the hyperbola of a parameter vector (:func:`fit_kernels.coefficients`, C held)."""
    a, b, d, e, f = fit_kernels.coefficients(np.asarray(p, dtype=float), float(c),
                                             bool(slope_one))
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

    :meth:`residuals_many` and :meth:`jacobian_many` take a stack of parameter vectors (one
    row a start): :meth:`residuals` and :meth:`jacobian`, what the scipy solver calls, are
    their one-row case, and :func:`screen` steps every start at once with them. All four are
    one compiled implementation, :func:`fleetsim.analysis.fit_kernels.evaluate` (its
    docstring lists the residuals); this class lays out its inputs once per fit.
    """

    def __init__(self, tvg_g, tvv_g, c: float, slope_one: bool,
                 path: PathTarget | None = None, physical: np.ndarray | None = None,
                 penalty: float = PENALTY_WEIGHT, daily_weight: float = DAILY_WEIGHT):
        self.x, self.y = np.asarray(tvg_g, float), np.asarray(tvv_g, float)
        self.c, self.slope_one, self.path = float(c), bool(slope_one), path
        self.daily_weight = float(daily_weight)
        self.weight = np.where(self.x < LOW_TVG_LIMIT_G, BELOW_200_WEIGHT, 1.0)
        self.y_scale = max(float(np.abs(self.y).max()), 1.0)
        self.grid = np.zeros(0) if physical is None else np.asarray(physical, float)
        self.penalty = float(penalty) / self.y_scale
        # The curve at the points, along the path and on the physical grid: one evaluation
        # for every residual.
        self.n_path = 0 if path is None else len(path.x)
        self.points = np.concatenate([self.x, path.x if path is not None else [], self.grid])
        # The kernel's arrays: an empty path where there is none.
        self._by_day = np.zeros((0, 0)) if path is None else np.ascontiguousarray(path.by_day)
        self._target = np.zeros(0) if path is None else path.daily_target_g
        self._tolerance = np.zeros(0) if path is None else path.tolerance_g()
        self._grid_dx = np.diff(self.grid)
        days, n_grid = len(self._target), len(self.grid)
        self.n_residuals = 2 * len(self.x) + days + (2 * n_grid - 1 if n_grid else 0) + 2

    def _evaluate(self, p, with_jacobian: bool):
        """(residuals, Jacobian or an empty array) of every row of ``p``."""
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(p, dtype=float)))
        res = np.empty((len(p), self.n_residuals))
        jac = np.empty((len(p), self.n_residuals, p.shape[1]) if with_jacobian else (0, 0, 0))
        fit_kernels.evaluate(
            p, (self.c, self.slope_one, self.points, len(self.x), self.y, self.weight,
                self.y_scale),
            (self.n_path, self._by_day, self._target, self._tolerance, self.daily_weight),
            (len(self.grid), self._grid_dx, 0.8 * START_TOLERANCE_G, self.penalty),
            with_jacobian, res, jac)
        return res, jac

    def residuals_many(self, p) -> np.ndarray:
        """Return the residuals of every row of ``p`` (one row a start, non-finite rows 1e6)."""
        return self._evaluate(p, False)[0]

    def jacobian_many(self, p) -> np.ndarray:
        """D residuals / d p of every row of ``p`` (starts × residuals × parameters).

        From the root's derivatives: one evaluation, where a finite difference costs one per
        parameter. Where the root, the value or a day's TVV is clamped, its derivative is 0, as the
        function is flat there.
        """
        return self._evaluate(p, True)[1]

    def residuals(self, p) -> np.ndarray:
        """Return the residuals at one parameter vector (the scipy solver's function)."""
        return self.residuals_many(np.asarray(p, float)[None, :])[0]

    def jacobian(self, p) -> np.ndarray:
        """Their Jacobian at one parameter vector (residuals × parameters)."""
        return self.jacobian_many(np.asarray(p, float)[None, :])[0]


def screen(problem: Objective, starts: np.ndarray, steps: int = SCREEN_STEPS):
    """Levenberg–Marquardt steps from every start at once (one row of ``starts`` each).

    The screening of :func:`fit_hyperbola`, whose only job is to tell which start lies in the best
    basin before one of them is solved to convergence. Each step solves the damped normal equations
    of every start together (Marquardt's scaling by the diagonal of JᵀJ, as ``x_scale='jac'`` does),
    keeps a step only where it lowers that start's cost, and damps that start more (×2) or less
    (×1/3) accordingly. Returns the last accepted parameters and their costs (sum of squared
    residuals).
    """
    p = np.array(starts, dtype=float)
    r = problem.residuals_many(p)
    cost = (r * r).sum(axis=1)
    damping = np.full(len(p), 1e-3)
    eye = np.eye(p.shape[1])
    for _ in range(steps):
        jac = problem.jacobian_many(p)
        jac_t = jac.transpose(0, 2, 1)
        grad = (jac_t @ r[..., None])[..., 0]
        normal = jac_t @ jac
        scale = np.maximum(np.diagonal(normal, axis1=1, axis2=2), 1e-12)
        lhs = normal + (damping[:, None] * scale)[:, :, None] * eye
        try:
            step = np.linalg.solve(lhs, -grad[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = np.array([np.linalg.lstsq(m, -g, rcond=None)[0] for m, g in zip(lhs, grad)])
        trial = p + step
        r_trial = problem.residuals_many(trial)
        cost_trial = (r_trial * r_trial).sum(axis=1)
        better = cost_trial < cost
        p[better], r[better], cost[better] = trial[better], r_trial[better], cost_trial[better]
        damping = np.where(better, damping / 3.0, damping * 2.0)
    return p, cost


def _settle_start(h: Hyperbola, x_max_g: float) -> Hyperbola:
    """Put the root at X = 0 exactly where rounding left it a hair above 0.

    A fit whose root at X = 0 is a hair above 0 (F a hair below 0, E > 0) dips to its clamp
    just after: rounding's shape, not the data's. F = 0 puts the root at 0 exactly, so the
    curve starts at 0 and never falls; kept if the curve stays physical.
    """
    if h.E > 0 and h.F < 0 and float(h(0.0)) <= START_TOLERANCE_G:
        settled = Hyperbola(h.A, h.B, h.C, h.D, h.E, 0.0)
        if physical_check(settled, x_max_g).ok:
            return settled
    return h


def _days_off(h: Hyperbola, path: PathTarget) -> float:
    """Return the worst day's error along the path in units of its tolerance (<= 1: all hold)."""
    return float(np.max(np.abs(path.daily(h) - path.daily_target_g) / path.tolerance_g(),
                        initial=0.0))


def _hold_the_days(best, refit, path: PathTarget, x_max_g: float):
    """Where the physical fit misses a day's TVV along the path by more than its tolerance.

    Weigh the days up (tenfold, :data:`DAILY_STEPS` times) and keep the first physical fit that
    holds them, else the physical fit that misses least: MOVES walks the curve along that path, so a
    day it gets right is worth a curve a little further from the points.
    """
    off = _days_off(best[1], path)
    weight = DAILY_WEIGHT
    for _ in range(DAILY_STEPS):
        if off <= 1.0:
            break
        weight *= 10.0
        found = refit(best[1], weight)
        if found is None or not physical_check(found[1], x_max_g).ok:
            continue
        found_off = _days_off(found[1], path)
        if found_off < off:
            best, off = found, found_off
    return best


@dataclass(frozen=True)
class FitOptions:
    """How :func:`fit_hyperbola` fits: every keyword it takes, with its default.

    Parameters
    ----------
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
    c : float
        The fixed C (module docstring): the group's published set's, else :data:`DEFAULT_C`.
    physical : bool
        Fit under the physical constraint (module docstring); False only for comparisons.
    x_max_g : float, optional
        The constraint's range ends here [g]; default :data:`PHYSICAL_SPAN` times the largest
        TVG of the points and the path's X.
    """

    slope_one: bool = False
    capacity_g: float | None = None
    name: str = "fit"
    path: PathTarget | None = None
    starts: list[Hyperbola] | None = None
    max_nfev: int = 4000
    c: float = DEFAULT_C
    physical: bool = True
    x_max_g: float | None = None


def fit_hyperbola(tvg_g, tvv_g, **options) -> FitResult:
    """Fit ``y = hyperbola(x)`` to TVG–TVV points, C fixed, the curve physical.

    Parameters
    ----------
    tvg_g, tvv_g : array_like
        Cumulative TVG and TVV of the curve's points [g], at least 6.
    **options
        The fields of :class:`FitOptions` (``slope_one``, ``capacity_g``, ``name``, ``path``,
        ``starts``, ``max_nfev``, ``c``, ``physical``, ``x_max_g``); an unknown one is a
        TypeError.

    Returns
    -------
    FitResult
        The best hyperbola, its :class:`Score` and a status: ``ok``; ``negative-discriminant:
        …`` when the root's argument is negative at some fitted points (those points use 0
        under the root); ``not-converged``; or ``unphysical: …`` if no weight of the
        constraint made the curve hold it.

    References
    ----------
    .. [1] DELTA report, section IV.c (the fitting caveat below 200 g TVG).
    """
    opts = FitOptions(**options)
    x, y = np.asarray(tvg_g, float), np.asarray(tvv_g, float)
    if len(x) < 6:
        raise ValueError(f"fit_hyperbola: need at least 6 points, got {len(x)}")
    fit = _Fit(x, y, opts)
    screened = fit.screened()
    best = fit.held(fit.solve(screened[1], opts.path is not None) or screened)
    if opts.path is not None and opts.physical:
        best = _hold_the_days(best, lambda start, weight: fit.held(
            fit.solve(start, True, PENALTY_WEIGHT, weight), weight), opts.path, fit.x_max_g)
    return _result(best[1], best[2], x, y, fit)


class _Fit:
    """One :func:`fit_hyperbola` call's points, options, starts and constraint grid."""

    def __init__(self, x: np.ndarray, y: np.ndarray, opts: FitOptions):
        self.x, self.y, self.opts = x, y, opts
        capacity_g = opts.capacity_g
        if capacity_g is None:
            venting = np.flatnonzero(y > 0.05 * np.maximum(x, 1e-9))
            capacity_g = float(x[venting[0]]) if len(venting) else float(x.max())
        starts = opts.starts
        if starts is None:
            starts = [rescale(h, capacity_g / k) for h, k in _SEEDS]
            conic = algebraic_conic(x, y)
            if conic is not None:
                starts.append(conic)
            if opts.physical:
                starts.append(smooth_knee(capacity_g))
        self.starts = [with_c(h, opts.c) for h in starts]
        x_max_g = opts.x_max_g
        if x_max_g is None:
            path = opts.path
            reach = max(float(x.max()), float(path.x.max()) if path is not None and len(path.x)
                        else 0.0)
            x_max_g = PHYSICAL_SPAN * reach
        self.x_max_g = x_max_g
        # The constraint is fitted on a coarser grid than it is checked on (physical_check):
        # a fit that slips between the points is weighed up until the fine check holds.
        self.grid = (np.linspace(0.0, float(x_max_g), FIT_GRID_POINTS) if opts.physical
                     else None)

    def solve(self, start: Hyperbola, with_path: bool, penalty: float = PENALTY_WEIGHT,
              daily_weight: float = DAILY_WEIGHT):
        """Least squares from one start: (cost, hyperbola, success), or None."""
        o = self.opts
        problem = Objective(self.x, self.y, o.c, o.slope_one, o.path if with_path else None,
                            self.grid, penalty, daily_weight)
        try:
            sol = least_squares(problem.residuals, _pack(start, o.slope_one),
                                jac=problem.jacobian, method="trf", x_scale="jac",
                                max_nfev=o.max_nfev)
            h = _unpack(sol.x, o.c, o.slope_one)
        except (ValueError, FloatingPointError):  # FleetsimInputError is a ValueError too
            return None
        return float(np.sum(sol.fun ** 2)), h, sol.success

    def screened(self):
        """Every start on the points, briefly and all at once.

        The best as (cost, hyperbola, False), to be solved to convergence.
        """
        o = self.opts
        screened, costs = screen(Objective(self.x, self.y, o.c, o.slope_one, None, self.grid),
                                 np.array([_pack(h, o.slope_one) for h in self.starts]))
        for k in np.argsort(costs, kind="stable"):
            try:
                return float(costs[k]), _unpack(screened[k], o.c, o.slope_one), False
            except ValueError:  # not a conic the curve can be (C is held, so this is rare)
                continue
        raise ValueError("fit_hyperbola: no starting point converged")

    def held(self, found, daily_weight: float = DAILY_WEIGHT):
        """``found``, refitted with the constraint weighed up until it holds."""
        penalty = PENALTY_WEIGHT
        for _ in range(PENALTY_STEPS if self.opts.physical else 0):
            if found is None or physical_check(found[1], self.x_max_g).ok:
                break
            penalty *= 10.0  # the constraint weighed too little against the points
            stronger = self.solve(found[1], self.opts.path is not None, penalty, daily_weight)
            found = stronger if stronger is not None else found
        return found


def _result(h: Hyperbola, success: bool, x: np.ndarray, y: np.ndarray, fit: _Fit) -> FitResult:
    """Return the fit's result: its curve named, scored, checked and given its status."""
    opts = fit.opts
    if opts.physical:
        h = _settle_start(h, fit.x_max_g)
    h = Hyperbola(*h.coefficients, name=opts.name, source="fleetsim least-squares fit")
    s = score(h, x, y, opts.path)
    status = "ok" if success else "not-converged"
    if s.negative_discriminant:
        bad = x[h.negative_discriminant(x)]
        status = (f"negative-discriminant: {s.negative_discriminant} of {len(x)} points "
                  f"in [{bad.min():.1f}, {bad.max():.1f}] g")
    check = physical_check(h, fit.x_max_g)
    if opts.physical and not check.ok:
        status = f"unphysical: {check.describe()}"
    return FitResult(h, s, status, opts.slope_one, check)
