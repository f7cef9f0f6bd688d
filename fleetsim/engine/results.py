"""What a stepper hands back for one chunk of vehicles: arrays, never per-agent objects."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DAILY_FIELDS = ("tvg_g", "tvv_g", "backpurge_g", "drive_purge_g", "load_end_g")
HOURLY_FIELDS = ("tvg_g", "tvv_g", "backpurge_g", "load_g")
TRACE_FIELDS = ("tvg_g", "tvv_g", "load_g")


@dataclass
class ChunkResult:
    """Per-vehicle daily totals, weighted hourly sums of the chunk, and traces of a sample.

    daily[f] has shape (n_days, n_vehicles); hourly[f] (n_steps,) holds Σ weight·value over the
    chunk's vehicles; traces[f] (n_trace, n_steps) holds the first ``n_trace`` vehicles' hours.
    """

    daily: dict[str, np.ndarray]
    hourly: dict[str, np.ndarray]
    traces: dict[str, np.ndarray]
    weight_sum: float

    @classmethod
    def empty(cls, n_days: int, n: int, n_steps: int, n_trace: int, weight_sum: float):
        return cls(daily={f: np.zeros((n_days, n)) for f in DAILY_FIELDS},
                   hourly={f: np.zeros(n_steps) for f in HOURLY_FIELDS},
                   traces={f: np.zeros((n_trace, n_steps)) for f in TRACE_FIELDS},
                   weight_sum=weight_sum)


def trace_count(chunk_start: int, n: int, trace_vehicles: int) -> int:
    """How many of this chunk's vehicles fall in the group's trace sample (its first vehicles)."""
    return max(0, min(n, trace_vehicles - chunk_start))


def forward_fill_days(load_end: np.ndarray, written: np.ndarray, initial_load_g: float) -> None:
    """Days on which nothing happened keep the load of the day before (in place)."""
    last = None
    for d in range(load_end.shape[0]):
        if written[d]:
            last = d
        elif last is None:
            load_end[d] = initial_load_g
        else:
            load_end[d] = load_end[last]
