"""The fleet as arrays, sampled from a group's distributions or read from a table.

Randomness is drawn in fixed blocks of :data:`fleetsim.draws.SAMPLING_BLOCK` vehicles, each
from its own ``numpy.random.SeedSequence(seed, spawn_key=(group_index, block))``, so a
vehicle's attributes depend only on the seed, its group and its index, never on how the run
is chunked.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields
from pathlib import Path

import numba
import numpy as np
import pandas as pd

from fleetsim.config import Distribution, Group, Scenario
from fleetsim.draws import block_draws
from fleetsim.errors import (
    FleetsimInputError,
    check_finite_sum,
    describe_cell,
    describe_range,
    out_of_range,
)
from fleetsim.moves.fleet import VENTING_FUELS
from fleetsim.params.limits import VEHICLE_ATTRIBUTES, attribute_bounds, check_plausible
from fleetsim.tables import check_csv_rows

DEFAULT_FILL_FRACTION = 0.4  # MOVES' light-duty tankFillFraction
DEFAULT_CAPACITY_FRACTION = 1.0  # an ideal canister (report III)
_ATTR_ORDER = tuple(VEHICLE_ATTRIBUTES)  # column of the standard-normal draw for each attribute
TABLE_COLUMNS = ("vehicle_id", "weight", *_ATTR_ORDER)


@numba.njit(cache=True, nogil=True)
def _fill_ndtr(z, out):
    half_sqrt2 = math.sqrt(0.5)
    for i in range(z.size):
        x = z[i] * half_sqrt2
        if abs(x) < half_sqrt2:
            out[i] = 0.5 + 0.5 * math.erf(x)
        else:
            tail = 0.5 * math.erfc(abs(x))
            out[i] = 1.0 - tail if x > 0 else tail


def standard_normal_cdf(z) -> np.ndarray:
    """Φ(z), the standard normal CDF, element by element: the Gaussian copula's map from a
    normal score to a uniform one (``uniform`` and ``discrete`` attributes).

    The formula of Cephes' ``ndtr`` (SciPy's ``scipy.special.ndtr``): ½ + ½·erf(z/√2) near 0,
    else ½·erfc(|z|/√2) from the nearer tail, so the small tail stays exact; with the C
    library's erf and erfc. Compiled here, not imported from SciPy, because importing
    ``scipy.special`` would cost every run's start-up more than this one function is worth.
    """
    z = np.ascontiguousarray(z, dtype=float)
    out = np.empty_like(z)
    _fill_ndtr(z.reshape(-1), out.reshape(-1))
    return out


def load_compiled() -> None:
    """Numba's one-time setup (its target context) and Φ's cached kernel, loaded now. The
    ``fleetsim`` command calls this inside its collector-free import block
    (:func:`fleetsim.process.imports_without_collector`), so that the first chunk's sampling on
    the build thread, which the stepping waits for, does not pay it."""
    standard_normal_cdf(np.zeros(1))


@dataclass
class FleetChunk:
    """Vehicles ``start .. start + n`` of one group, one array per attribute (SI: see names)."""

    group: str
    group_index: int
    start: int  # index of the first vehicle within its group
    vehicle_id: np.ndarray  # int64 (or text, see FleetPlan.text_ids); unique in the group
    weight: np.ndarray  # share of the whole fleet; sums to 1 over all vehicles
    tank_gal: np.ndarray
    fill_fraction: np.ndarray
    headspace_gal: np.ndarray
    canister_g: np.ndarray
    capacity_fraction: np.ndarray
    rvp_psi: np.ndarray
    ethanol_pct: np.ndarray
    backpurge_fraction: np.ndarray
    #: share of each warming hour's TVG a leaking vehicle vents directly (0: no leak)
    leak_share: np.ndarray | None = None
    #: MOVES' fuelTypeID of each vehicle (MOVES fleets; None: every vehicle burns the fuel)
    fuel_type_id: np.ndarray | None = None
    #: canister load at the start of day 1 [g], set when the chunk is stepped (after its
    #: spin-up days, where the activity has them)
    initial_load_g: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.vehicle_id)

    @property
    def effective_capacity_g(self) -> np.ndarray:
        """f·K [g]."""
        return self.capacity_fraction * self.canister_g

    @property
    def leaking(self) -> np.ndarray:
        """1.0 for a leaking vehicle, else 0.0 (its weighted mean is the leaking share)."""
        return (self.leaks > 0).astype(float)

    @property
    def leaks(self) -> np.ndarray:
        """Per-vehicle leak share (zeros when the group has no leaks)."""
        return self.leak_share if self.leak_share is not None else np.zeros(len(self))

    @property
    def vents(self) -> np.ndarray:
        """True for a vehicle that burns the scenario's fuel and so generates vapor (gasoline
        and E85 flex-fuel); False for diesel and electric vehicles (docs/model.md §8)."""
        if self.fuel_type_id is None:
            return np.ones(len(self), dtype=bool)
        return np.isin(self.fuel_type_id, VENTING_FUELS)

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)}


@dataclass(frozen=True)
class FleetPlan:
    """How many vehicles each group has and their weights, before any vehicle is built."""

    scenario: Scenario
    sizes: tuple[int, ...]
    group_shares: tuple[float, ...]  # normalised group weights
    tables: tuple[pd.DataFrame | None, ...]
    id_offsets: tuple[int, ...]
    #: True when some table's vehicle_id values are text: then every vehicle_id of the run is
    #: text (sampled vehicles' numbers written out), so the column has one type.
    text_ids: bool = False
    trip_table: pd.DataFrame | None = None  # [activity] trips, checked against the fleet

    @property
    def n_vehicles(self) -> int:
        return sum(self.sizes)

    def chunks(self, chunk_size: int):
        """(group_index, start, stop) for every chunk, in vehicle order."""
        for gi, n in enumerate(self.sizes):
            for start in range(0, n, chunk_size):
                yield gi, start, min(n, start + chunk_size)

    def build(self, gi: int, start: int, stop: int) -> FleetChunk:
        group = self.scenario.groups[gi]
        table = self.tables[gi]
        if table is None:
            values = _sample(group, gi, start, stop, self.scenario.seed)
            within = np.full(stop - start, 1.0 / self.sizes[gi])
        else:
            part = table.iloc[start:stop]
            values = {c: part[c].to_numpy(dtype=float) for c in _ATTR_ORDER if c in part}
            within = part["weight"].to_numpy(dtype=float) / table["weight"].sum()
        ids = (table["vehicle_id"].iloc[start:stop].to_numpy()
               if table is not None and "vehicle_id" in table
               else np.arange(self.id_offsets[gi] + start, self.id_offsets[gi] + stop,
                              dtype=np.int64))
        if self.text_ids:
            ids = ids.astype(str).astype(object)
        chunk = _assemble(self.scenario, group, gi, start, stop, values,
                          within * self.group_shares[gi], ids)
        if group.moves is not None:
            from fleetsim.moves.fleet import fuel_draws, leak_draws

            chunk.fuel_type_id = fuel_draws(self.scenario.seed, gi, start, stop,
                                            group.moves.fuel_shares)
            leaking = leak_draws(self.scenario.seed, gi, start, stop,
                                 group.moves.vehicle_leak_fraction)
            chunk.leak_share = np.where(leaking & chunk.vents, group.moves.leak_share, 0.0)
        return chunk


def plan_fleet(scenario: Scenario) -> FleetPlan:
    """Read the vehicle tables and size every group (validating what a table holds)."""
    tables = tuple(read_vehicle_table(g, i) if g.table is not None else None
                   for i, g in enumerate(scenario.groups))
    sizes = tuple(len(t) if t is not None else g.vehicles for g, t in zip(scenario.groups, tables))
    total_weight = sum(g.weight for g in scenario.groups)
    offsets = tuple(int(x) for x in np.concatenate([[0], np.cumsum(sizes)[:-1]]))
    text_ids = any(t is not None and "vehicle_id" in t and t["vehicle_id"].dtype == object
                   for t in tables)
    trip_table = None
    activity = scenario.activity
    if activity is not None and activity.trips is not None:
        from fleetsim.activity import read_trip_table

        ids = [(g.name, t["vehicle_id"].to_numpy() if t is not None and "vehicle_id" in t
                else np.arange(off, off + n))
               for g, t, off, n in zip(scenario.groups, tables, offsets, sizes)]
        trip_table = read_trip_table(activity.trips, "activity.trips", ids,
                                     scenario.total_hours)
    return FleetPlan(scenario, sizes, tuple(g.weight / total_weight for g in scenario.groups),
                     tables, offsets, text_ids, trip_table)


def build_fleet(scenario: Scenario) -> FleetChunk:
    """The whole fleet as one chunk per group, concatenated (small fleets and tests)."""
    plan = plan_fleet(scenario)
    parts = [plan.build(gi, s, e) for gi, s, e in plan.chunks(max(plan.sizes))]
    return concatenate(parts)


def concatenate(parts: list[FleetChunk]) -> FleetChunk:
    first = parts[0]
    arrays = {k: np.concatenate([p.arrays()[k] for p in parts]) for k in first.arrays()}
    return FleetChunk(group="+".join(dict.fromkeys(p.group for p in parts)),
                      group_index=first.group_index, start=first.start, **arrays)


# ------------------------------------------------------------------------------------------------


def read_vehicle_table(group: Group, gi: int) -> pd.DataFrame:
    """Load and validate a group's vehicle table (CSV or Parquet)."""
    key = f"groups[{gi}].table"
    path: Path = group.table
    try:
        if path.suffix.lower() == ".parquet":
            df = pd.read_parquet(path)
            # A column written as pandas' index (``set_index("vehicle_id")``) is that column.
            if any(name is not None for name in df.index.names):
                df = df.reset_index()
        else:
            check_csv_rows(path, key)
            # index_col=False: pandas would otherwise make a ragged row's first field the index.
            df = pd.read_csv(path, index_col=False, dtype={"vehicle_id": str},
                             skipinitialspace=True, keep_default_na=False, na_values=[""])
    except FleetsimInputError:
        raise
    except Exception as exc:  # noqa: BLE001 - any reader failure is the user's malformed file
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FleetsimInputError(f"{key}: {path.name}: cannot read it: {first}") from None
    unknown = [c for c in df.columns if c not in TABLE_COLUMNS]
    if unknown:
        raise FleetsimInputError(f"{key}: {path.name}: unknown column {unknown[0]!r}; "
                                 f"allowed: {', '.join(TABLE_COLUMNS)}")
    if df.empty:
        raise FleetsimInputError(f"{key}: {path.name}: has no vehicles")
    for col in df.columns:
        if col in dict(group.attributes):
            raise FleetsimInputError(f"groups[{gi}].{col}: given both as a group value and as a "
                                     f"column of {path.name}; keep one")
    if "weight" not in df:
        df["weight"] = 1.0
    if "vehicle_id" in df:
        df["vehicle_id"] = table_ids(df["vehicle_id"], key, path.name)
    for col in ("weight", *[c for c in _ATTR_ORDER if c in df]):
        values = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        bounds = dict(low=0.0) if col == "weight" else attribute_bounds(col)
        bad = out_of_range(values, **bounds)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            cell = df[col].iloc[row]
            got = describe_cell(cell)
            raise FleetsimInputError(
                f"{key}: {path.name}: row {row + 2} column {col}: must be "
                f"{describe_range(**bounds)}, got {got}")
        if col != "weight":
            check_plausible(f"{key}: {path.name}: column {col}", values, col)
        df[col] = values
    check_finite_sum(f"{key}: {path.name}: column weight", df["weight"].to_numpy())
    if df["weight"].sum() <= 0:
        raise FleetsimInputError(f"{key}: {path.name}: weights must not all be 0")
    has = set(df.columns) | set(dict(group.attributes))
    if "canister_g" not in has:
        raise FleetsimInputError(f"{key}: {path.name}: needs a canister_g column "
                                 f"(or the group's canister_g)")
    if "tank_gal" not in has and "headspace_gal" not in has:
        raise FleetsimInputError(f"{key}: {path.name}: needs tank_gal (with fill_fraction) or "
                                 f"headspace_gal")
    return df.reset_index(drop=True)


#: A plain integer as an id: an optional minus, then digits without leading zeros, that fits
#: int64 ("+5", "007", "5.0" and "1e3" are text, kept as written).
_PLAIN_INTEGER = re.compile(r"^-?(?:0|[1-9]\d{0,18})\Z")
_INT64 = np.iinfo(np.int64)


def table_ids(ids: pd.Series, key: str, file_name: str) -> pd.Series:
    """A table's own vehicle ids: kept as text unless every value is a plain integer (then
    int64); an empty id, or two ids that are the same, are refused with their rows."""
    if ids.dtype.kind == "u" and len(ids) and int(ids.max()) > _INT64.max:
        row = int(np.argmax(ids.to_numpy() > _INT64.max))
        raise FleetsimInputError(f"{key}: {file_name}: row {row + 2} column vehicle_id: "
                                 f"{int(ids.iloc[row])} is larger than {_INT64.max} (int64); "
                                 "give such ids as text")
    text = ids.map(lambda v: "" if v is None or (isinstance(v, float) and math.isnan(v))
                   else str(v).strip())
    blank = np.flatnonzero((text == "").to_numpy())
    if len(blank):
        raise FleetsimInputError(f"{key}: {file_name}: row {blank[0] + 2} column vehicle_id: "
                                 "is empty; every vehicle needs an id")
    plain = ids.dtype.kind in "iu" or all(
        _PLAIN_INTEGER.match(v) and _INT64.min <= int(v) <= _INT64.max for v in text)
    # Ids that read alike are the same id: as numbers when every one is a plain integer.
    same = text.map(int) if plain else text
    repeats = same.duplicated(keep=False).to_numpy()
    if repeats.any():
        rows = np.flatnonzero(repeats)
        first = rows[same.to_numpy()[rows] == same.to_numpy()[rows[0]]]
        raise FleetsimInputError(f"{key}: {file_name}: column vehicle_id: {text.iloc[rows[0]]!r} "
                                 f"repeats (rows {first[0] + 2} and {first[1] + 2}); ids must be "
                                 "unique in a table")
    return same.astype(np.int64) if plain else text.astype(object)


def _sample(group: Group, gi: int, start: int, stop: int, seed: int) -> dict[str, np.ndarray]:
    """Draw attributes for vehicles ``start..stop`` of a sampled group, block by block."""
    z = block_draws(seed, (gi,), start, stop,
                    lambda rng, n: rng.standard_normal((n, len(_ATTR_ORDER))))
    col = {name: z[:, i] for i, name in enumerate(_ATTR_ORDER)}
    rho = group.tank_canister_correlation
    if rho:
        # Gaussian copula: tank size (or headspace) and canister capacity share a normal score.
        size_key = "tank_gal" if group.attribute("tank_gal") is not None else "headspace_gal"
        col["canister_g"] = rho * col[size_key] + math.sqrt(1.0 - rho * rho) * col["canister_g"]
    values = {}
    for name, spec in group.attributes:
        values[name] = _transform(spec, col[name], stop - start)
        _check_sampled(values[name], name, gi)
    return values


def _transform(spec, z: np.ndarray, n: int) -> np.ndarray:
    """Map standard-normal scores to the attribute's distribution, then clip to min/max."""
    if not isinstance(spec, Distribution):
        return np.full(n, float(spec))
    if spec.dist == "normal":
        x = spec.param("mean") + spec.param("sd") * z
    elif spec.dist == "lognormal":
        mean, sd = spec.param("mean"), spec.param("sd")
        sigma2 = math.log1p((sd / mean) ** 2)  # mean and sd are of the variable itself
        x = np.exp(math.log(mean) - sigma2 / 2 + math.sqrt(sigma2) * z)
    elif spec.dist == "uniform":
        low, high = spec.param("low"), spec.param("high")
        x = low + (high - low) * standard_normal_cdf(z)
    else:
        vals = np.asarray(spec.param("values"), dtype=float)
        w = np.asarray(spec.param("weights", np.ones(len(vals))), dtype=float)
        edges = np.cumsum(w) / w.sum()
        at = np.searchsorted(edges, standard_normal_cdf(z), side="right")
        x = vals[np.minimum(at, len(vals) - 1)]
    if spec.min is not None or spec.max is not None:
        x = np.clip(x, spec.min, spec.max)
    return x


def _check_sampled(values: np.ndarray, name: str, gi: int) -> None:
    bounds = attribute_bounds(name)
    if np.any(out_of_range(values, **bounds)):
        raise FleetsimInputError(
            f"groups[{gi}].{name}: sampled values fall outside "
            f"{describe_range(**bounds)}; add min/max bounds")
    check_plausible(f"groups[{gi}].{name}: sampled values", values, name)


def _assemble(scenario: Scenario, group: Group, gi: int, start: int, stop: int,
              values: dict[str, np.ndarray], weight: np.ndarray,
              vehicle_id: np.ndarray) -> FleetChunk:
    n = stop - start

    def get(name, default):
        if name in values:
            return values[name]
        spec = group.attribute(name)
        if spec is not None:  # a table group's constant
            return np.full(n, float(spec))
        return np.full(n, float(default))

    nan = float("nan")
    if "headspace_gal" in values or group.attribute("headspace_gal") is not None:
        headspace = get("headspace_gal", nan)
        tank = get("tank_gal", nan)
        if np.any(headspace > tank):
            raise FleetsimInputError(f"groups[{gi}].headspace_gal: must be <= tank_gal")
        fill = 1.0 - headspace / tank
    else:
        tank = get("tank_gal", nan)
        fill = get("fill_fraction", DEFAULT_FILL_FRACTION)
        headspace = tank * (1.0 - fill)
    return FleetChunk(
        group=group.name, group_index=gi, start=start,
        vehicle_id=vehicle_id,
        weight=weight, tank_gal=tank, fill_fraction=fill, headspace_gal=headspace,
        canister_g=get("canister_g", nan),
        capacity_fraction=get("capacity_fraction", DEFAULT_CAPACITY_FRACTION),
        rvp_psi=get("rvp_psi", scenario.fuel.rvp_psi),
        ethanol_pct=get("ethanol_pct", scenario.fuel.ethanol_pct),
        backpurge_fraction=get("backpurge_fraction", scenario.canister.backpurge_fraction),
    )
