"""Fleet TVG–TVV curves of one group of a run (report IV.a, V.b, VI; docs/model.md §4)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from fleetsim.moves.fleet import FUEL_TYPES, VENTING_FUELS
from fleetsim.physics.curves import (
    normalized_curve_from_sums,
    normalized_tvg,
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


def rebatch(parts, rows: int = BATCH_ROWS):
    """Re-cut dicts of equal-length columns into batches of exactly ``rows``, in order.

    The last may be short. Sums over the batches are then the same bytes however the parts were
    cut.
    """
    pending, buffered = [], 0
    for part in parts:
        n = len(next(iter(part.values())))
        if n == 0:
            continue
        pending.append(part)
        buffered += n
        while buffered >= rows:
            whole = _joined(pending)
            yield {c: v[:rows] for c, v in whole.items()}
            pending, buffered = [{c: v[rows:] for c, v in whole.items()}], buffered - rows
    if buffered:
        yield _joined(pending)


def _joined(parts: list[dict]) -> dict:
    return parts[0] if len(parts) == 1 else {c: np.concatenate([p[c] for p in parts])
                                             for c in parts[0]}


def group_batches(vehicle_files, group: str, columns: list[str], rows: int = BATCH_ROWS):
    """Read the group's rows of a table's Parquet file(s) in batches of ``rows`` vehicles.

    Exactly ``rows``, counted from the group's first (:func:`rebatch`), however the files were
    cut.
    """
    stored = [FUEL_COLUMN if c == VENTS else c for c in columns]

    def read():
        for path in vehicle_files:
            for batch in pq.ParquetFile(path).iter_batches(batch_size=rows,
                                                           columns=["group", *stored]):
                batch = batch.filter(pc.equal(batch.column("group"), group))
                yield {c: (vents_of(batch.column(FUEL_COLUMN)) if c == VENTS
                           else batch.column(c).to_numpy()) for c in columns}

    return rebatch(read(), rows)


#: A vehicle that burns the scenario's fuel (FleetChunk.vents), read back from ``fuel_type``.
VENTS, FUEL_COLUMN = "vents", "fuel_type"
#: fuel_type names that generate vapor (gasoline and E85 flex-fuel; docs/model.md §8).
VENTING_NAMES = tuple(FUEL_TYPES[f] for f in VENTING_FUELS)
#: The vehicle columns the fleet curves need.
CURVE_COLUMNS = ["weight", "effective_capacity_g", "capacity_fraction", VENTS]


def vents_of(fuel_type) -> np.ndarray:
    """Return True where a fuel_type column (Arrow) names a fuel that generates vapor."""
    return pc.is_in(fuel_type, value_set=pa.array(VENTING_NAMES)).to_numpy(zero_copy_only=False)


def venting_weights(weight: np.ndarray, vents: np.ndarray) -> np.ndarray:
    """Return the weights the fleet's curves and average vehicle take.

    The vehicles that burn the fuel (docs/model.md §8), or every vehicle where none does (a group of
    diesel and electric vehicles only, whose aggregate is then weighted by its venting share, 0).
    """
    masked = np.where(vents, weight, 0.0)
    return masked if masked.sum() > 0 else weight
#: Fleets of at most this many vehicles keep CURVE_COLUMNS in memory as they are stepped (24
#: bytes a vehicle: 100 MB at most); larger ones read them back from vehicles.parquet.
KEEP_VEHICLES = 1 << 22


class CurveColumns:
    """:data:`CURVE_COLUMNS` of every chunk, kept as the chunks are stepped.

    So that the analysis need not read ``vehicles.parquet`` back (and need not wait for it to be
    written). Batched as :func:`group_batches` batches the file, so the curves are the same bytes
    either way.
    """

    def __init__(self, n_vehicles: int):
        self.parts: dict[str, list] | None = {} if n_vehicles <= KEEP_VEHICLES else None

    def keep(self, chunk) -> None:
        """Keep the chunk's curve columns (nothing when the group is too large to keep)."""
        if self.parts is not None:  # copies: a column may be a view that holds a whole matrix
            self.parts.setdefault(chunk.group, []).append(
                (chunk.start, {c: np.array(getattr(chunk, c)) for c in CURVE_COLUMNS}))

    def batches(self, group: str):
        """Return the group's batches, or None when this run did not keep them."""
        if self.parts is None:
            return None
        return rebatch(p for _, p in sorted(self.parts.get(group, []), key=lambda x: x[0]))


def group_curves(batches, points_g, average_capacity_g: float):
    """Return the ``weighted`` (IV.a) and ``normalized`` (VI) curves of a group at ``points_g`` [g].

    ``batches`` are the group's :data:`CURVE_COLUMNS` (:func:`group_batches` of the run's
    vehicles file(s), or :meth:`CurveColumns.batches`), so the memory it needs does not grow
    with the fleet. The normalized curve converts back with K̄ [g].
    """
    points = np.asarray(points_g, dtype=float)
    # Over the vehicles that burn the fuel; over all of them too where some do not, for the
    # group none of whose vehicles does (venting_weights).
    sums = {True: np.zeros((4, len(points))), False: np.zeros((4, len(points)))}
    total = {True: 0.0, False: 0.0}

    def part(batch, w):
        return np.vstack([*threshold_sums(points, batch["effective_capacity_g"], w),
                          *threshold_sums(normalized_tvg(points, average_capacity_g),
                                          batch["capacity_fraction"], w)])

    for batch in batches:
        w, vents = batch["weight"], batch[VENTS]
        masked = w if vents.all() else np.where(vents, w, 0.0)
        mine = part(batch, masked)
        sums[True] += mine
        sums[False] += mine if masked is w else part(batch, w)
        total[True] += float(masked.sum())
        total[False] += float(w.sum())
    if total[True] <= 0:  # no vehicle burns the fuel: the curves of all of them
        sums[True], total[True] = sums[False], total[False]
    sums, total = sums[True], total[True]
    return {"weighted": weighted_curve_from_sums(points, sums[0], sums[1], total),
            "normalized": normalized_curve_from_sums(points, sums[2], sums[3], total,
                                                     average_capacity_g)}
