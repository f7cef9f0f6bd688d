"""Fleet TVG–TVV curves of one group of a run (report IV.a, V.b, VI; MODEL.md §4)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from fleetsim.physics.curves import (
    normalized_curve_from_sums,
    threshold_sums,
    weighted_curve_from_sums,
)

BATCH_ROWS = 1 << 20


def curve_grid(max_effective_capacity_g: float, max_tvg_g: float | None, points: int):
    """TVG grid [g]: 0 .. ``max_tvg_g`` (default max(500, 2.5 × the largest f·K), to 50 g)."""
    if max_tvg_g is None:
        max_tvg_g = 50.0 * np.ceil(max(500.0, 2.5 * max_effective_capacity_g) / 50.0)
    return np.linspace(0.0, max_tvg_g, points)


def simulated_curve(trace_tvg_g, trace_tvv_g, trace_weight, grid_g):
    """Bin the run's own point cloud into a weighted fleet curve (report V.b).

    Each traced vehicle contributes its pairs (cumulative TVG, cumulative TVV) at its warming
    hours; cooling hours are removed and the warming hours closed up, as the report does for E77.
    At each grid TVG the curve is the weighted mean TVV of the vehicles whose cloud reaches it.

    Parameters
    ----------
    trace_tvg_g, trace_tvv_g : numpy.ndarray, shape (n_vehicles, n_steps)
        Hourly TVG and TVV of the traced vehicles [g].
    trace_weight : numpy.ndarray, shape (n_vehicles,)
    grid_g : numpy.ndarray
        TVG values at which to evaluate [g].

    Returns
    -------
    tvv_g, weight_share : numpy.ndarray
        Fleet TVV at each grid point [g] (NaN where no vehicle reaches it) and the share of the
        traced weight behind it.
    """
    total = np.zeros_like(grid_g)
    covered = np.zeros_like(grid_g)
    for tvg, tvv, w in zip(trace_tvg_g, trace_tvv_g, trace_weight):
        warming = tvg > 0
        x = np.concatenate([[0.0], np.cumsum(tvg[warming])])
        y = np.concatenate([[0.0], np.cumsum(tvv[warming])])
        reach = grid_g <= x[-1]
        total[reach] += w * np.interp(grid_g[reach], x, y)
        covered[reach] += w
    with np.errstate(invalid="ignore", divide="ignore"):
        tvv = np.where(covered > 0, total / covered, np.nan)
    return tvv, covered / max(float(np.sum(trace_weight)), 1e-300)


def group_batches(vehicle_files, group: str, columns: list[str], rows: int = BATCH_ROWS):
    """The group's rows in batches of exactly ``rows`` vehicles counted from the group's first
    (the last may be short), however the files were cut: sums over them are then the same
    bytes for any chunking or engine."""
    pending, buffered = [], 0
    for path in vehicle_files:
        for batch in pq.ParquetFile(path).iter_batches(batch_size=rows,
                                                       columns=["group", *columns]):
            batch = batch.filter(pc.equal(batch.column("group"), group))
            if batch.num_rows == 0:
                continue
            pending.append(batch)
            buffered += batch.num_rows
            while buffered >= rows:
                whole = pa.Table.from_batches(pending).combine_chunks()
                head = whole.slice(0, rows)
                yield {c: head.column(c).to_numpy() for c in columns}
                rest = whole.slice(rows)
                pending, buffered = rest.to_batches(), rest.num_rows
    if buffered:
        whole = pa.Table.from_batches(pending).combine_chunks()
        yield {c: whole.column(c).to_numpy() for c in columns}


def group_curves(vehicle_files, group: str, points_g, average_capacity_g: float):
    """The ``weighted`` (IV.a) and ``normalized`` (VI) curves of a group at ``points_g`` [g].

    Streams the group's rows of the run's vehicles Parquet file(s) in batches, so the memory it
    needs does not grow with the fleet. The normalized curve converts back with K̄ [g].
    """
    points = np.asarray(points_g, dtype=float)
    sums = np.zeros((4, len(points)))
    total = 0.0
    columns = ["weight", "effective_capacity_g", "capacity_fraction"]
    for batch in group_batches(vehicle_files, group, columns):
        w = batch["weight"]
        sums[0:2] += threshold_sums(points, batch["effective_capacity_g"], w)
        sums[2:4] += threshold_sums(points / average_capacity_g, batch["capacity_fraction"], w)
        total += float(w.sum())
    return {"weighted": weighted_curve_from_sums(points, sums[0], sums[1], total),
            "normalized": normalized_curve_from_sums(points, sums[2], sums[3], total,
                                                     average_capacity_g)}
