"""The residuals of :class:`fleetsim.analysis.fit.Objective` and their Jacobian, compiled.

A fit evaluates its residuals some hundreds of times on a few hundred points (the curve's
points, the aggregate's path, the physical grid) for a handful of starts: arrays too small for
NumPy's per-operation cost to pay, so each evaluation was some forty NumPy calls of overhead.
This is the one implementation (``Objective`` only lays out its inputs and calls it), one loop
over the points of each start, element-wise in the order the NumPy version wrote each
expression. Without fastmath: no reassociation, no fused multiply-adds. Only the daily sums
along the path are added in a plain loop where NumPy's product left the order to BLAS.

The residuals, in order, for each start (a row of ``p``):

* the points' errors, ``w·(y(x) − y)/s`` (``s`` the largest |y|, at least 1);
* at the points, the root's missing part, ``√max(−q, 0)/(2|C|)/s`` (``q`` the root's argument);
* with a path, each day's TVV error in units of its tolerance, times the daily weight;
* with a physical grid (G points): ``P·max(y(0) − aim, 0)``, ``P·max(−rise, 0)`` and
  ``P·max(rise − (1 − 1e-6)·dx, 0)`` of each of its G − 1 steps (``P`` the penalty over ``s``);
* the asymptotic slope above 1, ``P·s·max(m − (1 − 1e-6), 0)`` (0 without a grid);
* the root's argument below 0 at its least over the grid's range, ``P·√(−q*)/(2C)``.

A row with a non-finite residual is 1e6 throughout; a Jacobian row with a non-finite entry is 0.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


def warm_up() -> None:
    """Load the compiled kernels before a fit is asked for.

    A third of a second, spent as the run starts (:func:`fleetsim.analysis.report.start_fits`),
    before the fit worker is forked, which then finds them loaded (this process fits too, where the
    worker has not started a fit).
    """
    coefficients(np.zeros(5), 0.0, False)
    lowest_root_argument(1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0)


@_jit
def coefficients(p, c, slope_one):
    """Return (A, B, D, E, F) of a parameter vector ``p`` (C is held).

    With ``slope_one`` the parameters are (B, D, E, F) and A = −(B + C), so that C·1² + B·1 + A = 0.
    """
    if slope_one:
        b, d, e, f = p[0], p[1], p[2], p[3]
        return -(b + c), b, d, e, f
    return p[0], p[1], p[2], p[3], p[4]


@_jit
def lowest_root_argument(a, b, c, d, e, f, x_max):
    """(x*, q*): where over 0…x_max the root's argument α·x² + β·x + γ is least.

    And its value (as :func:`fleetsim.analysis.fit.lowest_discriminant`, one curve).
    """
    alpha = b * b - 4.0 * a * c
    beta = 2.0 * b * e - 4.0 * c * d
    gamma = e * e - 4.0 * c * f
    at_end = alpha * x_max * x_max + beta * x_max + gamma
    x = x_max if at_end < gamma else 0.0
    vertex = -beta / (2.0 * alpha) if alpha > 0.0 else -1.0
    if vertex > 0.0 and vertex < x_max:
        x = vertex
    return x, alpha * x * x + beta * x + gamma


@_jit
def evaluate(p, curve, path, grid, with_jacobian, res, jac):
    """Residuals (``res``: starts × residuals) and, ``with_jacobian``.

    Their derivatives (``jac``: starts × residuals × parameters) of every row of ``p``, in place.

    ``curve`` is ``(c, slope_one, points, n, y, weight, y_scale)``: ``points`` holds the
    curve's points (``n``), the path's X (the warming steps' starts, then their ends) and the
    physical grid. ``path`` is ``(n_path, by_day, target, tolerance, daily_weight)``:
    ``by_day`` (days × warming steps) sums the steps' TVV by day. ``grid`` is ``(n_grid,
    grid_dx, start_aim, penalty)``: the curve's start is aimed ``start_aim`` [g] below its
    bound; ``penalty`` is the constraint's weight over ``s``.
    """
    c, slope_one, points, n, _, _, y_scale = curve
    n_path = path[0]
    n_grid, _, _, penalty = grid
    n_points = points.shape[0]
    # values, raw roots, the roots' arguments and their derivatives at every point
    scratch = (np.empty(n_points), np.empty(n_points), np.empty(n_points),
               np.zeros((n_points, 5)))
    full = np.zeros((res.shape[1], 5))
    tvv = np.empty(max(n_path // 2, 1))
    for i in range(p.shape[0]):
        a, b, d, e, f = coefficients(p[i], c, slope_one)
        _roots(points, (a, b, c, d, e, f), with_jacobian, scratch)
        out = res[i]
        if with_jacobian:
            full[:, :] = 0.0
        row = _point_residuals(curve, b, e, scratch, with_jacobian, out, full)
        row = _daily_residuals(n, path, scratch, tvv, with_jacobian, out, full, row)
        row = _grid_residuals(n + n_path, grid, scratch[0], scratch[3], with_jacobian, out,
                              full, row)
        row = _slope_residual((a, b, c), n_grid, (penalty, y_scale), with_jacobian, out, full,
                              row)
        _argument_residual((a, b, c, d, e, f), n_grid, points[n_points - 1], penalty,
                           with_jacobian, out, full, row)
        _finite_row(out)
        if with_jacobian:
            _jacobian_row(full, slope_one, jac, i)


@_jit
def _roots(points, conic, with_jacobian, scratch):
    """Return the curve's value, raw root and root argument at every point.

    And with the Jacobian the value's derivatives by (A, B, D, E, F).
    """
    a, b, c, d, e, f = conic
    values, raw, disc, d_values = scratch
    two_c, four_c = 2.0 * c, 4.0 * c
    for j in range(points.shape[0]):
        x = points[j]
        bxe = b * x + e
        q = bxe * bxe - four_c * (a * x * x + d * x + f)
        r = (-bxe + math.sqrt(max(q, 0.0))) / two_c
        disc[j], raw[j], values[j] = q, r, max(r, 0.0)
        if with_jacobian:
            if r > 0.0:
                half = 0.5 / math.sqrt(q) if q > 0.0 else 0.0
                d_values[j, 0] = (-4.0 * c * x * x * half) / two_c
                d_values[j, 1] = (-x + 2.0 * bxe * x * half) / two_c
                d_values[j, 2] = (-4.0 * c * x * half) / two_c
                d_values[j, 3] = (-1.0 + 2.0 * bxe * half) / two_c
                d_values[j, 4] = (-4.0 * c * half) / two_c
            else:
                d_values[j, :] = 0.0


@_jit
def _point_residuals(curve, b, e, scratch, with_jacobian, out, full):
    """Return the points' errors, then the root's missing part at each; the next row."""
    c, _, points, n, y, weight, y_scale = curve
    values, _, disc, d_values = scratch
    for j in range(n):
        out[j] = weight[j] * (values[j] - y[j]) / y_scale
        if with_jacobian:
            scale = weight[j] / y_scale
            for t in range(5):
                full[j, t] = d_values[j, t] * scale
    d_disc = np.empty(5)
    for j in range(n):
        q = disc[j]
        out[n + j] = math.sqrt(max(-q, 0.0)) / (2.0 * abs(c)) / y_scale
        if with_jacobian and q < 0.0:
            x = points[j]
            bxe = b * x + e
            g = -0.5 / math.sqrt(-q) / (2.0 * abs(c))
            d_disc[0], d_disc[1], d_disc[2] = -4.0 * c * x * x, 2.0 * bxe * x, -4.0 * c * x
            d_disc[3], d_disc[4] = 2.0 * bxe, -4.0 * c
            for t in range(5):
                full[n + j, t] = d_disc[t] * g / y_scale
    return 2 * n


@_jit
def _daily_residuals(n, path, scratch, tvv, with_jacobian, out, full, row):
    """Fill the daily residuals: each day's TVV along the path against its target.

    A day's TVV is its warming steps' TVV, clamped at 0, summed by day; the next row.
    """
    n_path, by_day, target, tolerance, daily_weight = path
    values, d_values = scratch[0], scratch[3]
    m = n_path // 2
    for s in range(m):
        tvv[s] = max(0.0, values[n + m + s] - values[n + s])
    for dd in range(by_day.shape[0]):
        total = 0.0
        for s in range(m):
            total += tvv[s] * by_day[dd, s]
        out[row + dd] = daily_weight * (total - target[dd]) / tolerance[dd]
        if with_jacobian:
            scale = daily_weight / tolerance[dd]
            for t in range(5):
                dt = 0.0
                for s in range(m):
                    if values[n + m + s] - values[n + s] > 0.0:
                        dt += by_day[dd, s] * (d_values[n + m + s, t] - d_values[n + s, t])
                full[row + dd, t] = dt * scale
    return row + by_day.shape[0]


@_jit
def _grid_residuals(g0, grid, values, d_values, with_jacobian, out, full, row):
    """Return the physical constraint on the grid (its points from ``g0``).

    The start below its aim, no fall, no rise steeper than 1; the next row.
    """
    n_grid, grid_dx, start_aim, penalty = grid
    if not n_grid:
        return row
    start = values[g0] - start_aim
    out[row] = penalty * max(start, 0.0)
    if with_jacobian and start > 0.0:
        for t in range(5):
            full[row, t] = penalty * d_values[g0, t]
    for s in range(n_grid - 1):
        rise = values[g0 + s + 1] - values[g0 + s]
        steep = rise - (1.0 - 1e-6) * grid_dx[s]
        out[row + 1 + s] = penalty * max(-rise, 0.0)
        out[row + n_grid + s] = penalty * max(steep, 0.0)
        if with_jacobian:
            for t in range(5):
                d_rise = d_values[g0 + s + 1, t] - d_values[g0 + s, t]
                if -rise > 0.0:
                    full[row + 1 + s, t] = penalty * -d_rise
                if steep > 0.0:
                    full[row + n_grid + s, t] = penalty * d_rise
    return row + 2 * n_grid - 1


@_jit
def _slope_residual(abc, n_grid, weights, with_jacobian, out, full, row):
    """Return the asymptotic slope above 1 (``weights``: the penalty and s); the next row."""
    a, b, c = abc
    penalty, y_scale = weights
    out[row] = 0.0
    slope_disc = b * b - 4.0 * a * c
    if n_grid and slope_disc > 0.0:
        root = math.sqrt(slope_disc)
        over = (-b + root) / (2.0 * c) - (1.0 - 1e-6)
        if over > 0.0:
            out[row] = penalty * over * y_scale
            if with_jacobian:
                scale = penalty * y_scale
                full[row, 0] = scale * -1.0 / root
                full[row, 1] = scale * (-1.0 + b / root) / (2.0 * c)
    return row + 1


@_jit
def _argument_residual(conic, n_grid, x_max, penalty, with_jacobian, out, full, row):
    """Return the root's argument at its least over the grid's range 0…``x_max``, below 0."""
    a, b, c, d, e, f = conic
    out[row] = 0.0
    if n_grid:
        x, q = lowest_root_argument(a, b, c, d, e, f, x_max)
        if q < 0.0:
            root = math.sqrt(-q)
            out[row] = penalty * root / (2.0 * c)
            if with_jacobian:
                scale = -penalty / (4.0 * c * root)
                bxe = b * x + e
                full[row, 0] = -4.0 * c * x * x * scale
                full[row, 1] = 2.0 * bxe * x * scale
                full[row, 2] = -4.0 * c * x * scale
                full[row, 3] = 2.0 * bxe * scale
                full[row, 4] = -4.0 * c * scale


@_jit
def _finite_row(out):
    """Return a row with a non-finite residual is 1e6 throughout."""
    for j in range(out.shape[0]):
        if not math.isfinite(out[j]):
            out[:] = 1e6
            return


@_jit
def _jacobian_row(full, slope_one, jac, i):
    """Row ``i`` of the Jacobian by the fit's parameters (0 throughout if one is not finite).

    A = −(B + C) with slope 1: d/dB gains −d/dA; the parameters are then (B, D, E, F).
    """
    n_par = 4 if slope_one else 5
    ok = True
    for j in range(full.shape[0]):
        if slope_one:
            jac[i, j, 0] = full[j, 1] - full[j, 0]
            for t in range(1, 4):
                jac[i, j, t] = full[j, t + 1]
        else:
            for t in range(5):
                jac[i, j, t] = full[j, t]
        for t in range(n_par):
            if not math.isfinite(jac[i, j, t]):
                ok = False
    if not ok:
        jac[i, :, :] = 0.0
