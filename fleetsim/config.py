"""What a run is made of: the frozen dataclasses a scenario becomes.

Nothing here reads a file or checks a value: :mod:`fleetsim.scenario` turns a TOML file into
these (parsing, validation, MOVES expansion), and every later layer reads them. Units are in the
field names or their comments (°F, psi, inHg, gal, g, min, h).
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fleetsim.params.moves_defaults import BACKPURGE_FRACTION

#: Drive purge time constant τ [min] (load *= exp(−minutes/τ)); docs/conventions.md: its basis.
DEFAULT_PURGE_TIME_CONSTANT_MIN = 20.0
#: The group name of a run's whole-fleet rows: no user group can take it (names are letters,
#: digits, '-' and '_').
WHOLE_FLEET = "(all)"
#: ``[activity] first_day``: the weekday of the run's day 1.
WEEKDAYS = ("monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday")
#: ``[scenario] engine`` (and ``--engine``): the two steppers of one process, and Dask.
ENGINES = ("vectorized", "agents", "dask")
#: ``[scenario]``'s defaults (the other sections' are their dataclasses' field defaults).
DEFAULT_ENGINE, DEFAULT_SEED, DEFAULT_DAYS = "vectorized", 0, 3


def default(cls, name: str):
    """The default of field ``name`` of config dataclass ``cls``: each default is written once,
    in the field, and :mod:`fleetsim.scenario` reads it from there."""
    return next(f.default for f in dataclasses.fields(cls) if f.name == name)


@dataclass(frozen=True)
class MovesKey:
    """What a model-year group of a MOVES fleet is, with its cumTVVCoeffs row."""

    source_type: int
    year: int
    model_year: int
    age: int
    reg_class: int
    model_year_group: int
    age_group: int
    tvv_equation: str
    leak_equation: str
    leak_fraction: float
    leak_share: float
    row: tuple  # the cumTVVCoeffs row: (column, value) pairs, MOVES' 24 columns in order
    #: (fuelTypeID, share of the model year's vehicles) from sampleVehiclePopulation
    fuel_shares: tuple[tuple[int, float], ...] = ((1, 1.0),)
    #: MOVES' gasoline terms: (regClassFraction of fuel type 1, that regClass's cumTVVCoeffs
    #: row) for each regClass; the fractions sum to gasoline's share (docs/model.md §8)
    gasoline_rows: tuple[tuple[float, tuple], ...] = ()
    #: the vehicle attributes the group gave itself (they replace MOVES' values)
    given: frozenset[str] = frozenset()
    #: the share of the group under an I/M program (MOVES' IMAdjustFract; moves_fleet.im_coverage)
    im_coverage: float = 0.0

    def value(self, column: str):
        """One column of the cumTVVCoeffs row."""
        return dict(self.row)[column]

    def moves_average(self, column: str) -> float:
        """MOVES' stmyTVVCoeffs value of a column for gasoline: Σ regClassFraction × value."""
        return float(sum(f * _im_or_not(dict(row), column) for f, row in self.gasoline_rows))

    @property
    def vehicle_leak_fraction(self) -> float:
        """The chance a vehicle of the model year leaks: leakFraction outside an I/M program,
        leakFractionIM inside, mixed by the group's ``im_coverage`` (MOVES' emissionQuant
        = IM × IMAdjustFract + non-IM × (1 − IMAdjustFract), TVV-9)."""
        return self._mixed(self.leak_fraction, _im_or_not(dict(self.row), "leakFractionIM"))

    def moves_leak_fraction(self) -> float:
        """MOVES' own leak fraction of the model year's average vehicle, I/M mixed in (its
        blend is linear in the leak fraction, so mixing the fractions mixes the rates)."""
        return self._mixed(self.moves_average("leakFraction"),
                           self.moves_average("leakFractionIM"))

    def _mixed(self, outside: float, inside: float) -> float:
        return (1.0 - self.im_coverage) * outside + self.im_coverage * inside

    @property
    def gasoline_share(self) -> float:
        """MOVES' share of fuel type 1 (gasoline) in the model year (sampleVehiclePopulation)."""
        return float(dict(self.fuel_shares).get(1, 0.0))

    def reg_class_terms(self, leak_shares: dict) -> tuple[tuple, ...]:
        """MOVES' TVV-5 of each gasoline regClass r, for a model year of several regClasses.

        ``(f_r / Σf, f_r · lf_r, k_r, tvvEquation_r, regClassID)``: MOVES vents each regClass
        on its own equation with its own stmyTVVEquations leak fraction, which is lf_r scaled by
        f_r (I/M mixed in), and weights it by f_r again; ``leak_shares``: leakEquation label ->
        k.
        Empty for one regClass (its term is the model year's own blend).
        """
        if len(self.gasoline_rows) < 2:
            return ()
        total = sum(f for f, _ in self.gasoline_rows)
        return tuple(
            (f / total, self._mixed(f * _im_or_not(r, "leakFraction"),
                                    f * _im_or_not(r, "leakFractionIM")),
             leak_shares[str(r["leakEquation"])], str(r["tvvEquation"]), int(r["regClassID"]))
            for f, r in ((f, dict(row)) for f, row in self.gasoline_rows))


def _im_or_not(row: dict, column: str) -> float:
    """A cumTVVCoeffs value, leakFractionIM falling back on leakFraction where MOVES has none
    (MOVES' ``coalesce(leakFractionIM, leakFraction)``)."""
    value = row[column]
    if column == "leakFractionIM" and (value is None or value != value):
        return row["leakFraction"]
    return value


@dataclass(frozen=True)
class Distribution:
    """A sampled vehicle attribute: ``dist`` with its parameters and optional bounds (clipped)."""

    dist: str
    params: tuple[tuple[str, Any], ...]
    min: float | None = None
    max: float | None = None

    def param(self, key: str, default=None):
        return dict(self.params).get(key, default)


Attribute = float | Distribution


@dataclass(frozen=True)
class Group:
    name: str
    weight: float
    vehicles: int
    attributes: tuple[tuple[str, Attribute], ...] = ()
    table: Path | None = None
    tank_canister_correlation: float = 0.0
    published_curve: str | None = None  # for the aggregate-published method and comparisons
    average_capacity_g: float | None = None  # K̄; default: the weighted mean canister_g
    published_capacity_g: float | None = None
    moves_fleet: tuple[int, int] | None = None  # (source_type, year) before expansion
    population: float | None = None  # vehicles of the real fleet the group stands for
    moves: MovesKey | None = None  # what a model-year group of a MOVES fleet is
    parent: str | None = None  # the MOVES fleet group a model-year group came from

    def attribute(self, key: str, default=None):
        return dict(self.attributes).get(key, default)


@dataclass(frozen=True)
class Event:
    type: str  # "park" or "drive"
    hours: int
    purge_fraction: float = 0.0


@dataclass(frozen=True)
class Environment:
    pressure_inhg: float
    ambient_f: tuple[float, ...]
    tank_temperature: str = "ambient"
    relative_humidity_pct: tuple[float, ...] | None = None  # moves_zone only (information)
    moves_zone: str | None = None  # the zone's label, e.g. "AZ state zone 40000, month 7"
    #: the month the run stands for (1..12: the MOVES zone's or [moves] month; None: not known),
    #: which a month's inventory counts the days of (analysis/inventory.py)
    month: int | None = None
    #: MOVES' zoneID of the moves_zone or [moves] county (its countyID is zoneID // 10 and its
    #: stateID countyID // 1000; None without a MOVES zone)
    moves_zone_id: int | None = None


@dataclass(frozen=True)
class Fuel:
    """The fuel the tanks hold: ``rvp_psi`` and ``ethanol_pct`` are what the physics vents."""

    rvp_psi: float
    ethanol_pct: float = 0.0
    #: ``[fuel] tank_rvp``: "scenario" (the fuel's RVP is the tanks') or "moves" (MOVES'
    #: AverageTankGasoline: weathered and commingled, moves/tank_fuel.py)
    tank_rvp: str = "scenario"
    #: the market fuel's RVP [psi] before MOVES' tank-fuel rule (None under "scenario")
    market_rvp_psi: float | None = None


@dataclass(frozen=True)
class Canister:
    backpurge_fraction: float = BACKPURGE_FRACTION  # MOVES' light-duty backPurgeFactor
    initial_load_g: float = 0.0
    backpurge_reference_drop_f: float | None = None
    backpurge_rule: str = "nightly"  # docs/model.md §3: "nightly" (D_d of each day) or "drop"


@dataclass(frozen=True)
class MovesActivity:
    """A MOVES database's own SourceHours and OpModeDistribution (analysis/moves_output.py).

    Rows of the county's off-network link (linkID = countyID × 100 + 1), the scenario's year and
    month: ``source_hours`` (sourceTypeID, ageID, hourDayID, sourceHours [h]) and ``cold_soak``
    (sourceTypeID, hourDayID, opModeFraction of opModeID 151, polProcessID 112). Either may be
    empty (the database has no such table).
    """

    source_hours: tuple[tuple[int, int, int, float], ...] = ()
    cold_soak: tuple[tuple[int, int, float], ...] = ()


#: ``[aggregate] moves_weights``: MOVES' own soak weights, or the simulated fleet's shares.
MOVES_WEIGHTS = ("moves", "fleet")


@dataclass(frozen=True)
class Aggregate:
    """Defaults for the aggregate-published method of groups that name no curve of their own."""

    published_curve: str | None = None
    published_capacity_g: float | None = None
    convention: str = "fleetsim"  # or "moves": MOVES5's own multiday algorithm (aggregate/moves)
    #: convention = "moves" on MOVES' sample days: "moves" weights the soaks as MOVES does
    #: (moves/soak_weights.py), "fleet" by the simulated fleet's own soak shares
    moves_weights: str = "moves"


@dataclass(frozen=True)
class Activity:
    """``[activity]``: every vehicle's own trips (fleetsim/activity.py)."""

    trips: Path | None = None  # a trip table: vehicle_id, day, start_min, duration_min
    source: str | None = None  # "moves-sample"
    first_day: str = "monday"
    purge_time_constant_min: float = DEFAULT_PURGE_TIME_CONSTANT_MIN
    #: moves-sample: whole days simulated before day 1 and not reported (docs/model.md §8)
    spin_up_days: int = 0


#: Vehicles per chunk by default. A chunk with per-vehicle activity holds every trip of its
#: days and their purges while it is built (spin-up included), two built at once: 10^6 cars on
#: MOVES' sample days peaked at 2.4-2.8 GB in chunks of 250,000, 1.27 GB in chunks of 81,920
#: (20 reduction blocks), and ran no slower (benchmarks/README.md).
CHUNK_SIZE = 250_000
ACTIVITY_CHUNK_SIZE = 81_920


@dataclass(frozen=True)
class Output:
    hourly_vehicles: bool = False
    trace_vehicles: int = 200
    #: vehicles per chunk; None: :data:`CHUNK_SIZE`, or :data:`ACTIVITY_CHUNK_SIZE` for a run
    #: with per-vehicle activity (:meth:`Scenario.chunk_size`)
    chunk_size: int | None = None


@dataclass(frozen=True)
class Analysis:
    curve_max_tvg_g: float | None = None
    curve_points: int = 201
    fit_curve: str = "weighted"  # the curve whose fit drives aggregate-fit and the MOVES export
    bootstrap: int = 0  # resamples of vehicles for 5–95 % bands (analysis/bootstrap.py)
    #: False: no hyperbola fits (no aggregate-fit method, no fits rows, no cumtvvcoeffs*.csv),
    #: for runs that need only the daily comparison
    fits: bool = True


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    seed: int
    engine: str
    environment: Environment
    fuel: Fuel
    canister: Canister
    events: tuple[Event, ...]
    groups: tuple[Group, ...]
    aggregate: Aggregate = field(default_factory=Aggregate)
    output: Output = field(default_factory=Output)
    analysis: Analysis = field(default_factory=Analysis)
    activity: Activity | None = None
    source_text: str = ""
    base_dir: Path = Path(".")
    path: Path | None = None  # the scenario file, when read from one
    #: ``[moves] database``: where it is (password hidden), and each MOVES table's source.
    moves_database: str | None = None
    moves_inputs: tuple[tuple[str, str], ...] = ()
    #: a MOVES database's own activity of the county's off-network link, for moves_output
    moves_activity: MovesActivity | None = None

    @property
    def chunk_size(self) -> int:
        """Vehicles per chunk: ``[output] chunk_size``, else the default for the run's kind."""
        if self.output.chunk_size is not None:
            return self.output.chunk_size
        return ACTIVITY_CHUNK_SIZE if self.activity is not None else CHUNK_SIZE

    @property
    def total_hours(self) -> int:
        return sum(e.hours for e in self.events)

    @property
    def n_days(self) -> int:
        """Days of the run's clock: its hours in whole days, at least one."""
        return max(1, -(-self.total_hours // 24))

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.source_text.encode()).hexdigest()
