"""The rows of the per-vehicle tables (vehicles, vehicle_daily, vehicle_hourly) laid out from a
stepped chunk, and the parts the Dask engine writes of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from fleetsim import activity as activity_mod
from fleetsim.activity import StepEvents
from fleetsim.engine.results import DAILY_FIELDS, ChunkResult
from fleetsim.engine.timeline import Timeline
from fleetsim.fleet import FleetChunk
from fleetsim.io.schema import constant_text
from fleetsim.io.writer import RunWriter, write_part
from fleetsim.moves.fleet import FUEL_TYPES

_VEHICLE_COLUMNS = ("weight", "tank_gal", "fill_fraction", "headspace_gal", "canister_g",
                    "capacity_fraction", "rvp_psi", "ethanol_pct", "backpurge_fraction")
#: Opt-in per-vehicle hourly rows are written in row groups of about this many rows.
HOURLY_ROWS_PER_GROUP = 1_000_000


class HourlyVehicleSink:
    """Streams opt-in per-vehicle hourly rows as row groups of about a million rows."""

    def __init__(self, writer: RunWriter, chunk: FleetChunk, timeline: Timeline):
        self.writer, self.chunk, self.timeline = writer, chunk, timeline
        self.buffer: list[tuple[int, list[np.ndarray]]] = []
        self.rows = 0

    def __call__(self, k, tvg, tvv, backpurge, load) -> None:
        self.buffer.append((k, [tvg.copy(), tvv.copy(), backpurge.copy(), load.copy()]))
        self.rows += len(load)
        if self.rows >= HOURLY_ROWS_PER_GROUP:
            self.flush()

    def flush(self) -> None:
        if not self.buffer:
            return
        n = len(self.chunk)
        ks = np.array([k for k, _ in self.buffer])
        cols = [np.concatenate([v[i] for _, v in self.buffer]) for i in range(4)]
        self.writer.append("vehicle_hourly", {
            "vehicle_id": np.tile(self.chunk.vehicle_id, len(ks)),
            "group": constant_text(self.chunk.group, n * len(ks)),
            "hour": np.repeat(self.timeline.step_hour[ks], n).astype(np.int32),
            "day": np.repeat(self.timeline.step_day[ks] + 1, n).astype(np.int32),
            "moves_hour_id": np.repeat(self.timeline.moves_hour_id[ks], n),
            "tvg_g": cols[0], "tvv_g": cols[1], "backpurge_g": cols[2], "load_g": cols[3],
        })
        self.buffer, self.rows = [], 0


def moves_columns(chunk: FleetChunk, moves) -> dict:
    """model_year, age, leaking, tvv_equation and fuel_type of a MOVES fleet's vehicles (else
    empty, and gasoline)."""
    n = len(chunk)
    return {"model_year": np.full(n, moves.model_year if moves else -1, dtype=np.int32),
            "age": np.full(n, moves.age if moves else -1, dtype=np.int32),
            "leaking": chunk.leaks > 0,
            "tvv_equation": constant_text(moves.tvv_equation if moves else "", n),
            "fuel_type": fuel_type_column(chunk)}


def fuel_type_column(chunk: FleetChunk) -> pa.Array:
    """Each vehicle's fuel type by name, laid out from its MOVES fuelTypeID (no n objects)."""
    if chunk.fuel_type_id is None:
        return constant_text(FUEL_TYPES[1], len(chunk))
    codes = sorted(FUEL_TYPES)
    index = np.searchsorted(codes, chunk.fuel_type_id).astype(np.int32)
    return pa.DictionaryArray.from_arrays(
        pa.array(index), pa.array([FUEL_TYPES[c] for c in codes])).cast(pa.string())


def chunk_tables(chunk: FleetChunk, res: ChunkResult, n_days: int,
                 events: StepEvents | None = None,
                 activity: str = "fleet-events", moves=None) -> tuple[dict, dict]:
    """The rows of vehicles.parquet and vehicle_daily.parquet for one chunk."""
    return vehicle_rows(chunk, activity, moves), daily_rows(chunk, res, n_days, events)


def vehicle_rows(chunk: FleetChunk, activity: str = "fleet-events", moves=None) -> dict:
    """The rows of vehicles.parquet for one chunk."""
    n = len(chunk)
    return {"vehicle_id": chunk.vehicle_id, "group": constant_text(chunk.group, n),
            **{c: getattr(chunk, c) for c in _VEHICLE_COLUMNS},
            "effective_capacity_g": chunk.effective_capacity_g,
            "initial_load_g": (chunk.initial_load_g if chunk.initial_load_g is not None
                               else np.full(n, np.nan)),
            "activity": constant_text(activity, n),
            **moves_columns(chunk, moves)}


def daily_rows(chunk: FleetChunk, res: ChunkResult, n_days: int,
               events: StepEvents | None = None) -> dict:
    """The rows of vehicle_daily.parquet for one chunk: vehicle-major, days within."""
    n = len(chunk)
    daily = {"vehicle_id": np.repeat(chunk.vehicle_id, n_days),
             "group": constant_text(chunk.group, n * n_days),
             "day": np.tile(np.arange(1, n_days + 1, dtype=np.int32), n)}
    for f in DAILY_FIELDS:
        daily[f] = res.daily[f].T.ravel()  # the stepper's (day, vehicle) arrays, transposed
    daily["trips"] = (events.trips_started.T.ravel().astype(np.int32) if events is not None
                      else np.zeros(n * n_days, dtype=np.int32))
    daily["drive_min"] = (events.drive_min.T.ravel() if events is not None
                          else np.zeros(n * n_days))
    return daily


def part_name(gi: int, start: int) -> str:
    """The name of a chunk's part, fixed by the chunk: a retried task replaces its own part."""
    return f"part-g{gi:03d}-v{start:012d}"


def write_chunk_parts(folder: str, scenario, n_days: int, gi: int, start: int,
                      chunk: FleetChunk, res: ChunkResult, events: StepEvents | None) -> None:
    """Write one chunk's vehicles and vehicle_daily parts (``--engine dask``)."""
    vehicles, daily = chunk_tables(chunk, res, n_days, events, activity_mod.describe(scenario),
                                   scenario.groups[gi].moves)
    name = part_name(gi, start)
    write_part(Path(folder), "vehicles", name, vehicles, scenario.sha256)
    write_part(Path(folder), "vehicle_daily", name, daily, scenario.sha256)
