"""What a stepper hands back for one chunk of vehicles: arrays, never per-agent objects.

Fleet sums are reduced in fixed blocks of :data:`REDUCTION_BLOCK` vehicles (aligned to the start
of the group), and the per-block partial sums are added only at the end of the run, in block
order. Chunks always start on a block boundary, so the floating-point sums, and with them every
output byte, are the same whatever the chunk size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DAILY_FIELDS = ("tvg_g", "tvv_g", "backpurge_g", "drive_purge_g", "load_end_g")
ACTIVITY_FIELDS = ("trips", "drive_min")  # from the activity, not the simulation
HOURLY_FIELDS = ("tvg_g", "tvv_g", "backpurge_g", "load_g")
#: Block sums a stepper reduces per park step: the hourly fields and the parked weight.
BLOCK_FIELDS = (*HOURLY_FIELDS, "parked")
TRACE_FIELDS = ("tvg_g", "tvv_g", "load_g")
REDUCTION_BLOCK = 4096


def n_blocks(n: int) -> int:
    return -(-n // REDUCTION_BLOCK)


def block_sums(values: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Sums over consecutive blocks of REDUCTION_BLOCK vehicles (the last may be short).

    ``values`` has vehicles on its last axis; the result has blocks there instead.
    """
    n = values.shape[-1]
    full = n // REDUCTION_BLOCK * REDUCTION_BLOCK
    if out is None:
        out = np.empty(values.shape[:-1] + (n_blocks(n),))
    if full:
        head = values[..., :full].reshape(values.shape[:-1] + (-1, REDUCTION_BLOCK))
        np.sum(head, axis=-1, out=out[..., : full // REDUCTION_BLOCK])
    if full < n:
        out[..., -1] = values[..., full:].sum(axis=-1)
    return out


def weighted_block_sums(weight: np.ndarray, values: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Block sums of ``weight · values`` in one pass and no temporary (a row-wise dot product)."""
    n = values.shape[-1]
    full = n // REDUCTION_BLOCK * REDUCTION_BLOCK
    if full:
        shape = (-1, REDUCTION_BLOCK)
        np.einsum("ij,ij->i", weight[:full].reshape(shape), values[:full].reshape(shape),
                  out=out[: full // REDUCTION_BLOCK])
    if full < n:
        out[-1] = np.einsum("i,i->", weight[full:], values[full:])
    return out


def snap_chunk_size(chunk_size: int) -> int:
    """Chunk sizes are rounded up to whole reduction blocks."""
    return max(1, -(-chunk_size // REDUCTION_BLOCK)) * REDUCTION_BLOCK


@dataclass
class ChunkResult:
    """Per-vehicle daily totals, block sums of weighted hourly values, traces of a sample.

    daily[f] has shape (n_days, n_vehicles); hourly[f] (n_steps, n_blocks) holds the block sums
    of weight·value (``parked``: of the weight of the vehicles parked in the step); traces[f]
    (n_trace, n_steps) holds the first ``n_trace`` vehicles' hours; weight (n_blocks,) the block
    sums of the weights.
    """

    daily: dict[str, np.ndarray]
    hourly: dict[str, np.ndarray]
    traces: dict[str, np.ndarray]
    weight: np.ndarray

    @classmethod
    def empty(cls, n_days: int, n: int, n_steps: int, n_trace: int, weight: np.ndarray):
        return cls(daily={f: np.zeros((n_days, n)) for f in DAILY_FIELDS},
                   hourly={f: np.zeros((n_steps, n_blocks(n))) for f in BLOCK_FIELDS},
                   traces={f: np.zeros((n_trace, n_steps)) for f in TRACE_FIELDS},
                   weight=block_sums(weight))

    @property
    def weight_sum(self) -> float:
        return float(self.weight.sum())

    def hourly_sum(self, name: str) -> np.ndarray:
        return self.hourly[name].sum(axis=1)


def trace_count(chunk_start: int, n: int, trace_vehicles: int) -> int:
    """How many of this chunk's vehicles fall in the group's trace sample (its first vehicles)."""
    return max(0, min(n, trace_vehicles - chunk_start))


def forward_fill_days(load_end: np.ndarray, written: np.ndarray,
                      initial_load_g: float | np.ndarray) -> None:
    """Days on which nothing happened keep the load of the day before (in place)."""
    last = None
    for d in range(load_end.shape[0]):
        if written[d]:
            last = d
        elif last is None:
            load_end[d] = initial_load_g
        else:
            load_end[d] = load_end[last]
