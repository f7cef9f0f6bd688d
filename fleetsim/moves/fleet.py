"""MOVES default fleets: ``[[groups]] moves_fleet = { source_type = 21, year = 2020 }``.

Each vehicle draws a model year from MOVES' age distribution of the source type and calendar
year (21 passenger car, 31 passenger truck, 32 light commercial truck; modelYear = year − age),
so the group expands into one group per model year, ``NAME/MYyyyy``, whose share of the fleet is
its share of the draws. From cumTVVCoeffs (regClass 20 for cars, 30 for trucks; the model year's
model-year group; the age's age group) a model year takes ``canister_g`` =
averageCanisterCapacity, ``tank_gal`` = tankSize, ``fill_fraction`` = tankFillFraction,
``backpurge_fraction`` = backPurgeFactor and its TVV equation label (T0…T5) as its published
curve, with K̄ = averageCanisterCapacity. Any attribute the group gives overrides MOVES'.
``capacity_fraction`` defaults to the E77 tests of the model year's technology: Tier 2 (T1,
2004+) Table 4, enhanced / Tier 1 (T2–T5, 1996–2003) and pre-enhanced (T0) Table 5 (as the
report's section VI does). A vehicle leaks with its key's leakFraction (a Bernoulli draw): a
leaker loses the share k of its leak label of every warming hour's TVG straight to the air.

Each vehicle draws its fuel type from sampleVehiclePopulation (stmyFraction of the source type
and model year, summed by fuelTypeID; docs/model.md §8): gasoline and E85 flex-fuel vehicles burn
the scenario's fuel; diesel and electric vehicles generate and vent no gasoline vapor (they
stay in the fleet's per-vehicle means as vehicles with 0 g) and do not leak.
"""

from __future__ import annotations

import dataclasses
import functools
import re

import numpy as np
import pandas as pd

from fleetsim.config import Distribution, MovesKey
from fleetsim.draws import block_draws
from fleetsim.errors import FleetsimInputError
from fleetsim.moves.tables import moves_table

SOURCE_TYPES = {21: "passenger car", 31: "passenger truck", 32: "light commercial truck"}
REG_CLASS = {21: 20, 31: 30, 32: 30}  # LDV, LDT
POL_PROCESS = 112
#: TVV equation labels -> fleetsim's published curves (MOVES' T0…T5; shared/moves/README.md).
CURVES = {"T0": "moves-t0", "T1": "moves-t1", "T2": "moves-t2", "T3": "moves-1996",
          "T4": "moves-1997", "T5": "moves-1998"}
#: Leak labels: the share k of a day's TVG that a leaking vehicle vents directly.
LEAK_SHARES = {"L0": 0.814, "L1": 0.79, "L2": 0.796, "L3": 0.524, "L4": 0.408, "L5": 0.388,
               "L6": 0.376, "L7": 0.365, "L8": 0.357, "L9": 0.351, "L10": 0.952, "L11": 0.782}
AGE_GROUPS = ((3, 0, 3), (405, 4, 5), (607, 6, 7), (809, 8, 9), (1014, 10, 14), (1519, 15, 19),
              (2099, 20, 200))
FLEET_KEY = 0xF1EE7  # spawn-key namespace of the model-year draws
LEAK_KEY = 0x1EA4  # spawn-key namespace of the leak draws
FUEL_KEY = 0xF0E1  # spawn-key namespace of the fuel-type draws
#: MOVES' fuelTypeID -> fleetsim's name (vehicles.parquet ``fuel_type``).
FUEL_TYPES = {1: "gasoline", 2: "diesel", 5: "e85", 9: "electric"}
#: The fuel types that burn the scenario's gasoline blend and so generate vapor.
VENTING_FUELS = (1, 5)


def cum_tvv_coeffs() -> pd.DataFrame:
    return moves_table("cumtvvcoeffs.csv")


def age_distribution() -> pd.DataFrame:
    return moves_table("sourcetypeagedistribution.csv")


def sample_vehicle_population() -> pd.DataFrame:
    return moves_table("samplevehiclepopulation.csv")


@functools.cache
def _stmy_sums(by: tuple[str, ...]) -> pd.Series:
    """sampleVehiclePopulation's stmyFraction summed by the columns ``by`` (every group at
    once: a model-year group's lookups were most of a MOVES fleet's scenario loading)."""
    return sample_vehicle_population().groupby(list(by)).stmyFraction.sum()


def fuel_shares(source_type: int, model_year: int) -> tuple[tuple[int, float], ...]:
    """(fuelTypeID, share) of a source type's vehicles of one model year: stmyFraction summed
    over engine technologies and regClasses, every fuel type of :data:`FUEL_TYPES`."""
    sums = _stmy_sums(("sourceTypeID", "modelYearID", "fuelTypeID"))
    try:
        by_fuel = sums.loc[(source_type, model_year)]
    except KeyError:
        raise FleetsimInputError(f"moves_fleet: no sampleVehiclePopulation rows for source type "
                                 f"{source_type}, model year {model_year}") from None
    return tuple((f, float(by_fuel.get(f, 0.0))) for f in FUEL_TYPES)


def reg_class_fractions(source_type: int, model_year: int,
                        fuel_type: int = 1) -> dict[int, float]:
    """regClassFraction of a fuel type (default gasoline, 1) by regClass (stmyFraction summed
    over engine technologies), as MOVES' regClassFractionOfSTMY: they sum to the fuel type's
    share, not 1."""
    sums = _stmy_sums(("sourceTypeID", "modelYearID", "fuelTypeID", "regClassID"))
    try:
        by_reg = sums.loc[(source_type, model_year, fuel_type)]
    except KeyError:
        return {}
    return {int(r): float(f) for r, f in by_reg.items() if f > 0}


def model_year_group_contains(group_id, model_year: int):
    """``2004`` is one year; ``19781995`` is 1978–1995. Elementwise over an array of group IDs
    (a bool for one)."""
    ids = np.asarray(group_id, dtype=np.int64)
    inside = np.where(ids < 10000, ids == model_year,
                      (ids // 10000 <= model_year) & (model_year <= ids % 10000))
    return inside if inside.ndim else bool(inside)


def age_group_of(age: int) -> int:
    return next(g for g, lo, hi in AGE_GROUPS if lo <= age <= hi)


def _coeffs_rows(table: pd.DataFrame, reg: int, age_group: int) -> tuple[np.ndarray, np.ndarray]:
    """(row positions, modelYearGroupID) of cumTVVCoeffs' polProcess-112 rows of a regClass
    and age group, in the table's order."""
    at = np.flatnonzero((table.regClassID == reg) & (table.ageGroupID == age_group)
                        & (table.polProcessID == POL_PROCESS))
    return at, table.modelYearGroupID.to_numpy()[at].astype(np.int64)


#: The shipped table's row positions, read once per (regClass, age group).
_default_rows = functools.cache(lambda reg, age_group: _coeffs_rows(cum_tvv_coeffs(), reg,
                                                                    age_group))


def coeffs_row(reg: int, model_year: int, age_group: int,
               table: pd.DataFrame | None = None) -> pd.Series:
    """The cumTVVCoeffs row (polProcess 112) of a regClass, model year and age group: the
    table's first whose model-year group contains the year (:func:`model_year_group_contains`).
    ``table``: a MOVES database's own cumTVVCoeffs (default: MOVES' shipped)."""
    at, groups = (_default_rows(reg, age_group) if table is None
                  else _coeffs_rows(table, reg, age_group))
    contains = model_year_group_contains(groups, model_year)
    if not contains.any():
        raise FleetsimInputError(f"moves_fleet: no cumTVVCoeffs row for regClass {reg}, model "
                                 f"year {model_year}, age group {age_group}")
    return (cum_tvv_coeffs() if table is None else table).iloc[at[np.argmax(contains)]]


def moves_key(source_type: int, year: int, age: int,
              coeffs: pd.DataFrame | None = None) -> MovesKey:
    """The cumTVVCoeffs row of a source type's vehicles of one age in a calendar year, with
    the model year's fuel shares and MOVES' gasoline regClass terms; ``coeffs``: a MOVES
    database's own cumTVVCoeffs (default: MOVES' shipped)."""
    reg, my, ag = REG_CLASS[source_type], year - age, age_group_of(age)
    r = coeffs_row(reg, my, ag, coeffs)
    gasoline = tuple((f, tuple(coeffs_row(rc, my, ag, coeffs).items()))
                     for rc, f in reg_class_fractions(source_type, my).items())
    return MovesKey(source_type, year, my, age, reg, int(r.modelYearGroupID), ag,
                    str(r.tvvEquation), str(r.leakEquation), float(r.leakFraction),
                    LEAK_SHARES[str(r.leakEquation)], tuple(r.items()),
                    fuel_shares(source_type, my), gasoline)


def check_source_type(source_type, key: str) -> None:
    """Refuse a source type fleetsim has no MOVES defaults for."""
    if source_type not in SOURCE_TYPES:
        raise FleetsimInputError(f"{key}.source_type: one of "
                                 f"{', '.join(f'{k} ({v})' for k, v in SOURCE_TYPES.items())}, "
                                 f"got {source_type!r}")


def model_year_counts(source_type: int, year: int, vehicles: int, seed: int, gi: int,
                      key: str, ages: pd.DataFrame | None = None) -> list[tuple[int, int]]:
    """(age, vehicles) for every age drawn: a multinomial of the group's vehicles over MOVES'
    age fractions (the same as each vehicle drawing its model year); ``ages`` (ageID,
    ageFraction) replaces MOVES' default distribution (a county database's own)."""
    check_source_type(source_type, key)
    dist = age_distribution()
    rows = dist[(dist.sourceTypeID == source_type) & (dist.yearID == year)].sort_values("ageID")
    if ages is not None:
        rows = ages.sort_values("ageID")
    if rows.empty:
        years = sorted(dist[dist.sourceTypeID == source_type].yearID.unique())
        raise FleetsimInputError(f"{key}.year: bundled calendar years are {years[0]}, "
                                 f"{years[1]}–{years[-1]}, got {year!r}")
    p = rows.ageFraction.to_numpy(dtype=float)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(FLEET_KEY, gi)))
    counts = rng.multinomial(vehicles, p / p.sum())
    return [(int(a), int(c)) for a, c in zip(rows.ageID, counts) if c > 0]


def e77_fractions(tvv_equation: str) -> tuple[float, ...]:
    """The E77 tests' capacity fractions of a TVV equation's technology (module docstring)."""
    from fleetsim.params.e77 import TABLE4_TIER2_BREAKTHROUGH, TABLE5_TIER1_BREAKTHROUGH

    tests = TABLE4_TIER2_BREAKTHROUGH if tvv_equation == "T1" else TABLE5_TIER1_BREAKTHROUGH
    return tuple(t.capacity_fraction for t in tests)


def model_year_group_name(fleet: str, model_year: int) -> str:
    """The name of a MOVES fleet's model-year group: ``NAME/MYyyyy``."""
    return f"{fleet}/MY{model_year}"


def is_model_year_group(name: str) -> bool:
    """True for a name :func:`model_year_group_name` makes."""
    return re.fullmatch(r".+/MY\d{4}", name) is not None


def split_model_year_group(name: str) -> tuple[str, int]:
    """(fleet, model year) of a name :func:`model_year_group_name` makes."""
    fleet, year = name.rsplit("/MY", 1)
    return fleet, int(year)


def expand(group, gi: int, seed: int, source_type: int, year: int, im_coverage: float | None,
           key: str, county=None) -> list:
    """The group's model-year groups (``NAME/MYyyyy``), MOVES' values under its own; with a
    county database's inputs (:class:`fleetsim.moves.county.CountyInputs`), its age
    distribution, fuel-type shares (AVFT), population and I/M where it has them. ``im_coverage``:
    the share of the group under an I/M program (MOVES' IMAdjustFract), whose vehicles leak with
    cumTVVCoeffs' leakFractionIM; None: each model year's from the county's IMCoverage (0
    without one)."""
    given = dict(group.attributes)
    ages = county.age_fractions.get(source_type) if county is not None else None
    avft = county.fuel_type_shares if county is not None else {}
    if county is not None and group.population is None and source_type in county.populations:
        group = dataclasses.replace(group, population=county.populations[source_type])
    parts = []
    for age, count in model_year_counts(source_type, year, group.vehicles, seed, gi, key, ages):
        k = moves_key(source_type, year, age,
                      county.cum_tvv_coeffs if county is not None else None)
        im = im_coverage if im_coverage is not None else (
            county.im_coverage.get((source_type, k.model_year), 0.0) if county is not None
            else 0.0)
        k = dataclasses.replace(k, im_coverage=im)
        if (source_type, k.model_year) in avft:
            k = dataclasses.replace(k, fuel_shares=avft[(source_type, k.model_year)])
        moves_values = {name: float(k.value(column)) for name, column in (
            ("canister_g", "averageCanisterCapacity"), ("tank_gal", "tankSize"),
            ("fill_fraction", "tankFillFraction"), ("backpurge_fraction", "backPurgeFactor"))}
        attributes = {**moves_values, "capacity_fraction": Distribution(
            "empirical", (("values", e77_fractions(k.tvv_equation)),))}
        if "headspace_gal" in given:
            attributes.pop("tank_gal")
            attributes.pop("fill_fraction")
        attributes.update(given)
        parts.append(dataclasses.replace(
            group, name=model_year_group_name(group.name, k.model_year),
            weight=group.weight * count / group.vehicles, vehicles=count,
            attributes=tuple(attributes.items()),
            population=(group.population * count / group.vehicles
                        if group.population is not None else None),
            published_curve=group.published_curve or CURVES[k.tvv_equation],
            published_capacity_g=(group.published_capacity_g
                                  or float(k.value("averageCanisterCapacity"))),
            moves=dataclasses.replace(k, given=frozenset(given)), parent=group.name))
    return parts


def fuel_draws(seed: int, gi: int, start: int, stop: int,
               shares: tuple[tuple[int, float], ...]) -> np.ndarray:
    """The fuelTypeID of vehicles ``start..stop`` of a model-year group (by block; a uniform
    draw against the cumulative shares, in :data:`FUEL_TYPES` order)."""
    ids = np.array([f for f, _ in shares], dtype=np.int8)
    cum = np.cumsum([s for _, s in shares])
    u = block_draws(seed, (FUEL_KEY, gi), start, stop, lambda rng, n: rng.random(n))
    # u · total: shares that sum to 1 within rounding still cover every draw.
    return ids[np.minimum(np.searchsorted(cum, u * cum[-1], side="right"), len(ids) - 1)]


def leak_draws(seed: int, gi: int, start: int, stop: int, leak_fraction: float) -> np.ndarray:
    """Which of vehicles ``start..stop`` of a model-year group leak (Bernoulli, by block)."""
    u = block_draws(seed, (LEAK_KEY, gi), start, stop, lambda rng, n: rng.random(n))
    return u < leak_fraction
