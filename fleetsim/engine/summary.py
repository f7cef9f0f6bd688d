"""A chunk's contribution to its group's totals, and the totals themselves.

Only block sums (one number per 4096 vehicles) and the trace sample travel from a chunk to the
analysis, so a chunk can be simulated anywhere (a Dask worker included) and the group's sums,
added block by block in vehicle order, come out the same bytes whatever the chunking.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fleetsim.engine.results import HOURLY_FIELDS, ChunkResult, block_sums
from fleetsim.fleet import FleetChunk

#: Vehicle attributes whose weighted means the aggregate method and the MOVES export need:
#: means over the vehicles that burn the scenario's fuel (docs/model.md §8: the average vehicle is
#: a gasoline one), where the attribute is known.
MEAN_COLUMNS = ("tank_gal", "fill_fraction", "headspace_gal", "canister_g", "rvp_psi",
                "ethanol_pct", "backpurge_fraction", "leaking")
#: The weighted share of a group's vehicles that burn the scenario's fuel (``mean("vents")``).
VENTING_SHARE = "vents"


@dataclass
class ChunkSummary:
    group_index: int
    start: int
    n_vehicles: int
    hourly: dict[str, np.ndarray]  # (n_steps, n_blocks) block sums of w·value
    weight: np.ndarray  # (n_blocks,)
    sums: dict[str, np.ndarray]  # block sums of w·attribute where known
    known: dict[str, np.ndarray]  # block sums of w where the attribute is known
    max_effective_capacity_g: float
    traces: dict[str, np.ndarray]
    soak_table: np.ndarray | None = None  # activity: StepEvents.soak_table (exact integers)
    drove: np.ndarray | None = None  # activity: weight of vehicles with a trip, per day (2^-50)
    soak_total: float = 0.0  # activity: Σ of the chunk's weights in the tables' units
    #: (sums, known) of MEAN_COLUMNS over every vehicle, where some do not burn the fuel
    every: dict = field(default_factory=dict)
    leak_excess: np.ndarray | None = None  # (n_days, n_blocks) w·(leakers' TVV − k·TVG)
    #: MOVES fleets: fuelTypeID -> (block sums of w, (n_days, n_blocks) block sums of w·daily
    #: TVV), for each fuel type the chunk has (the inventory by fuel type)
    by_fuel: dict = field(default_factory=dict)


def summarize(chunk: FleetChunk, res: ChunkResult, events=None) -> ChunkSummary:
    w = chunk.weight
    sums, known = {}, {}
    all_known = None  # block sums of w, shared by the columns known for every vehicle
    vents = chunk.vents
    for col in MEAN_COLUMNS:
        values = getattr(chunk, col)
        ok = np.isfinite(values) & vents
        if ok.all():  # the usual case: the same sums without masking
            if all_known is None:
                all_known = block_sums(w)
            sums[col], known[col] = block_sums(w * values), all_known
        else:
            sums[col], known[col] = _known_sums(w, values, ok)
    every = {}  # the same over every vehicle, for a group none of whose vehicles vents
    if not vents.all():
        every = {col: _known_sums(w, getattr(chunk, col), np.isfinite(getattr(chunk, col)))
                 for col in MEAN_COLUMNS}
    leak_excess = None
    if chunk.leak_share is not None and (chunk.leak_share > 0).any():
        # What a leaker vents beyond k·TVG: the breakthrough of the (1 − k)·TVG its canister
        # takes in fleetsim's model and not in MOVES' blend (docs/model.md §8, Leakers).
        leaks = chunk.leak_share
        excess = np.where(leaks > 0, res.daily["tvv_g"] - leaks * res.daily["tvg_g"], 0.0)
        leak_excess = np.stack([block_sums(w * day) for day in excess])
    sums[VENTING_SHARE] = block_sums(np.where(vents, w, 0.0))
    by_fuel = {}
    if chunk.fuel_type_id is not None:
        for fuel in np.unique(chunk.fuel_type_id):
            mine = chunk.fuel_type_id == fuel
            by_fuel[int(fuel)] = (block_sums(np.where(mine, w, 0.0)),
                                  np.stack([block_sums(np.where(mine, w * day, 0.0))
                                            for day in res.daily["tvv_g"]]))
    known[VENTING_SHARE] = all_known if all_known is not None else block_sums(w)
    n_trace = res.traces["load_g"].shape[0]
    traces = {**res.traces, "vehicle_id": chunk.vehicle_id[:n_trace], "weight": w[:n_trace],
              "capacity_fraction": chunk.capacity_fraction[:n_trace],
              "effective_capacity_g": chunk.effective_capacity_g[:n_trace]}
    return ChunkSummary(chunk.group_index, chunk.start, len(chunk), res.hourly, res.weight, sums,
                        known, float(chunk.effective_capacity_g.max()), traces,
                        events.soak_table if events is not None else None,
                        events.drove_weight if events is not None else None,
                        events.soak_total if events is not None else 0.0, every,
                        leak_excess, by_fuel)


def _known_sums(w: np.ndarray, values: np.ndarray, ok: np.ndarray) -> tuple:
    """Block sums of w·value and of w over the vehicles where ``ok``."""
    return block_sums(np.where(ok, w * values, 0.0)), block_sums(np.where(ok, w, 0.0))


@dataclass
class GroupTotals:
    """A group's totals from its chunk summaries (which may arrive in any order)."""

    name: str
    parts: list[ChunkSummary] = field(default_factory=list)

    def add(self, summary: ChunkSummary) -> None:
        self.parts.append(summary)

    def _ordered(self) -> list[ChunkSummary]:
        return sorted(self.parts, key=lambda p: p.start)

    def _blocks(self, get) -> np.ndarray:
        return np.concatenate([get(p) for p in self._ordered()], axis=-1)

    @property
    def n_vehicles(self) -> int:
        return sum(p.n_vehicles for p in self.parts)

    @property
    def weight_sum(self) -> float:
        return float(self._blocks(lambda p: p.weight).sum())

    @property
    def hourly(self) -> dict[str, np.ndarray]:
        """Σ weight·value per park step, added block by block in vehicle order."""
        return {f: self._blocks(lambda p, f=f: p.hourly[f]).sum(axis=1) for f in HOURLY_FIELDS}

    def mean(self, col: str) -> float:
        """Weighted mean of a vehicle attribute over the vehicles that burn the scenario's
        fuel where it is known (over every vehicle for a group none of whose vehicles does);
        ``mean(VENTING_SHARE)`` is the weighted share of those vehicles."""
        w = float(self._blocks(lambda p: p.known[col]).sum())
        if w <= 0 and col != VENTING_SHARE and any(p.every for p in self.parts):
            w = float(self._blocks(lambda p: p.every[col][1] if p.every else p.known[col]).sum())
            total = self._blocks(lambda p: p.every[col][0] if p.every else p.sums[col]).sum()
            return float(total) / w if w > 0 else float("nan")
        return float(self._blocks(lambda p: p.sums[col]).sum()) / w if w > 0 else float("nan")

    def leak_canister_tvv(self, n_days: int) -> np.ndarray:
        """Per day, the weighted mean per vehicle of what leakers vent beyond k·TVG [g]."""
        parts = [p for p in self._ordered() if p.leak_excess is not None]
        if not parts:
            return np.zeros(n_days)
        return np.concatenate([p.leak_excess for p in parts], axis=1).sum(axis=1) \
            / self.weight_sum

    def fuel_split(self) -> dict[int, tuple[float, np.ndarray]]:
        """fuelTypeID -> (weighted share of the group's vehicles, per day the weighted mean
        per vehicle of the group of what they vent [g]). Empty for a group that is no MOVES
        fleet (every vehicle burns the scenario's fuel). The shares sum to 1, the means to the
        group's daily TVV per vehicle."""
        fuels = sorted({f for p in self.parts for f in p.by_fuel})
        if not fuels:
            return {}
        n_days = next(len(p.by_fuel[fuels[0]][1]) for p in self.parts if fuels[0] in p.by_fuel)
        total = self.weight_sum
        out = {}
        for fuel in fuels:
            # A chunk without the fuel adds zero blocks, so the sums are the same bytes
            # whatever the chunking (as every block sum here).
            def blocks(p, i, fuel=fuel):
                if fuel in p.by_fuel:
                    return p.by_fuel[fuel][i]
                return np.zeros((n_days, len(p.weight)) if i else len(p.weight))
            w = float(self._blocks(lambda p: blocks(p, 0)).sum())
            tvv = self._blocks(lambda p: blocks(p, 1)).sum(axis=1)
            out[fuel] = (w / total, tvv / total)
        return out

    @property
    def venting_share(self) -> float:
        """Weighted share of the group's vehicles that burn the scenario's fuel
        (docs/model.md §8)."""
        return self.mean(VENTING_SHARE)

    @property
    def parked_share(self) -> np.ndarray:
        """Weighted share of the group's vehicles parked in each park step."""
        return self._blocks(lambda p: p.hourly["parked"]).sum(axis=1) / self.weight_sum

    def soak_shares(self) -> np.ndarray | None:
        """share[k, k0]: the weighted share of the group's vehicles parked in step k whose soak
        began at step k0 (activity runs; None otherwise; with spin-up days k0 counts the
        spin-up's steps first). Integer sums: any order, same bytes."""
        tables = [p.soak_table for p in self.parts if p.soak_table is not None]
        if not tables:
            return None
        # Over the group's total in the same units, so a fleet parked throughout has share 1.
        return np.sum(tables, axis=0) / sum(p.soak_total for p in self.parts)

    def drove_share(self) -> np.ndarray | None:
        """Weighted share of the group's vehicles with a trip on each day (activity runs)."""
        parts = [p.drove for p in self.parts if p.drove is not None]
        if not parts:
            return None
        return np.sum(parts, axis=0) / sum(p.soak_total for p in self.parts)

    @property
    def max_effective_capacity_g(self) -> float:
        return max(p.max_effective_capacity_g for p in self.parts)

    def trace(self, name: str) -> np.ndarray:
        """The traced vehicles' rows (vehicle by vehicle), in vehicle order."""
        return np.concatenate([p.traces[name] for p in self._ordered()])
