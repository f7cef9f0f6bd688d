"""A county's MOVES inputs from a MOVES database (:mod:`fleetsim.moves.database`), with MOVES'
own rules for combining its tables, and MOVES' defaults bundled with fleetsim for what the
database lacks. docs/conventions.md ("MOVES databases") states each rule; every value keeps
the name of the table it came from (:attr:`CountyInputs.sources`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from fleetsim.config import MovesActivity
from fleetsim.errors import FleetsimInputError
from fleetsim.moves.database import TABLES
from fleetsim.moves.fleet import CURVES, FUEL_TYPES, LEAK_SHARES, age_group_of
from fleetsim.moves.tables import CUMTVVCOEFFS_COLUMNS, moves_table
from fleetsim.moves.weather import ZoneWeather, zone_weather

#: Where a value came from when the database lacks its table.
DEFAULT = "fleetsim's MOVES5 defaults"
#: A table's shares must sum to 1 within this (MOVES stores them as FLOAT).
SHARE_TOLERANCE = 1e-4
#: MOVES' gasoline fuel subtypes are 10–19 (fuelSubtypeID // 10 == fuelTypeID 1).
GASOLINE_TYPE = 1


@dataclass(frozen=True)
class CountyInputs:
    """What a scenario takes from a MOVES database for one county, calendar year and month."""

    county: int
    year: int
    month: int
    label: str  # where the database is (password hidden)
    weather: ZoneWeather
    pressure_inhg: float | None
    #: the gasoline supply's formulations, (RVP [psi], ethanol [vol %], marketShare), or None
    fuel: tuple[tuple[float, float, float], ...] | None
    sources: tuple[tuple[str, str], ...]  # (MOVES table, where its values came from)
    age_fractions: dict  # source type -> DataFrame (ageID, ageFraction), or absent
    populations: dict  # source type -> vehicles (SourceTypeYear.sourceTypePopulation)
    fuel_type_shares: dict  # (source type, model year) -> ((fuelTypeID, share), ...)
    #: (source type, model year) -> MOVES' IMAdjustFract of gasoline (IMCoverage × IMFactor)
    im_coverage: dict = field(default_factory=dict)
    #: the database's own cumTVVCoeffs (polProcessID 112 rows, MOVES' columns), or None
    cum_tvv_coeffs: pd.DataFrame | None = None
    #: the database's own SourceHours and OpModeDistribution of the off-network link, or None
    activity: MovesActivity | None = None


def _bad(table: str, what: str, row=None) -> FleetsimInputError:
    where = f" (row {row})" if row is not None else ""
    return FleetsimInputError(f"moves.database: {table}{where}: {what}")


def _rows(frame: pd.DataFrame | None, **where) -> pd.DataFrame | None:
    if frame is None:
        return None
    mask = np.ones(len(frame), dtype=bool)
    for column, value in where.items():
        mask &= pd.to_numeric(frame[column], errors="coerce").to_numpy() == value
    return frame[mask]


def _one(tables: dict, table: str, column: str, **where) -> float | None:
    """The one value of ``column`` in ``table``'s rows ``where`` (None without the table or
    such a row); refuse several different values."""
    rows = _rows(tables[table], **where)
    if rows is None:
        return None
    values = pd.to_numeric(rows[column], errors="coerce").dropna().unique()
    if len(values) > 1:
        keys = ", ".join(f"{k} {v}" for k, v in where.items())
        raise _bad(table, f"{keys}: several {column} ({', '.join(map(str, values[:3]))}); "
                          "fleetsim takes one")
    return float(values[0]) if len(values) else None


def county_inputs(db, county: int, year: int, month: int, source_types) -> CountyInputs:
    """Read one county's MOVES inputs from ``db``.

    Parameters
    ----------
    db : CsvFolder or SqlDatabase
        From :func:`fleetsim.moves.database.open_database`.
    county : int
        MOVES countyID (state FIPS × 1000 + county FIPS, e.g. 26161).
    year, month : int
        MOVES yearID and monthID.
    source_types : iterable of int
        The light-duty source types the scenario's ``moves_fleet`` groups use.

    Returns
    -------
    CountyInputs
    """
    sources = {}
    tables = {name: db.table(name) for name in TABLES}

    pressure = None
    county_table = tables["County"]
    if county_table is not None:
        mine = _rows(county_table, countyID=county)
        if mine.empty:
            raise FleetsimInputError(f"moves.county: {county} is not in the database's County "
                                     f"table ({len(county_table)} counties)")
        pressure = _one(tables, "County", "barometricPressure", countyID=county)
        sources["County"] = db.label
    weather = _weather(db, tables, county, month, sources)
    ages = _age_fractions(tables["SourceTypeAgeDistribution"], year, source_types)
    if ages:
        sources["SourceTypeAgeDistribution"] = db.label
    populations = {}
    if tables["SourceTypeYear"] is not None:
        for st in source_types:
            population = _one(tables, "SourceTypeYear", "sourceTypePopulation",
                              yearID=year, sourceTypeID=st)
            if population is not None:
                if population < 0 or not np.isfinite(population):
                    raise _bad("SourceTypeYear", f"sourceTypeID {st}, yearID {year}: "
                                                 f"sourceTypePopulation must be >= 0, got "
                                                 f"{population:g}")
                populations[st] = population
        if populations:
            sources["SourceTypeYear"] = db.label
    shares = _fuel_type_shares(tables["AVFT"], source_types)
    if shares:
        sources["AVFT"] = db.label
    fuel = _fuel(tables, county, year, month, sources, db.label)
    im = _im_coverage(tables, county, year, source_types, sources, db.label)
    coeffs = _cum_tvv_coeffs(tables["cumTVVCoeffs"])
    if coeffs is not None:  # (without it MOVES' shipped cumTVVCoeffs, as in every run)
        sources["cumTVVCoeffs"] = db.label
    for name in ("County", "SourceTypeAgeDistribution", "SourceTypeYear", "AVFT",
                 "FuelSupply"):
        sources.setdefault(name, DEFAULT if name != "FuelSupply" else "the scenario's [fuel]")
    activity = _activity(tables, county, year, month, source_types, sources, db.label)
    return CountyInputs(county, year, month, db.label, weather, pressure, fuel,
                        tuple(sorted(sources.items())), ages, populations, shares, im, coeffs,
                        activity)


def _checked(rows: pd.DataFrame, table: str, column: str, key: str, allowed: str,
             ok) -> list[float]:
    """Return ``rows``' ``column`` as numbers, each finite and ``ok``; else one keyed line
    naming the table, the key, the row and what it must be."""
    values = pd.to_numeric(rows[column], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~(np.isfinite(values) & ok(values)))
    if len(bad):
        got = rows[column].iloc[bad[0]]
        got = got.item() if hasattr(got, "item") else got  # as the user wrote it
        raise _bad(table, f"{key}: {column} must {allowed}, got {got!r}", int(rows.index[bad[0]]))
    return values.tolist()


def _ints(column: pd.Series) -> list[int]:
    return pd.to_numeric(column).astype(int).tolist()


#: MOVES' polProcessID of THC from fuel vapor venting and opModeID of cold soak.
VENTING_POL_PROCESS, COLD_SOAK = 112, 151


def _activity(tables, county, year, month, source_types, sources, label) -> MovesActivity | None:
    """A database's own SourceHours and OpModeDistribution (cold soak) of the county's
    off-network link (countyID × 100 + 1, MOVES' link of road type 1) for the year and month,
    checked: hours >= 0 and fractions in 0..1, one keyed line each."""
    link = county * 100 + 1
    hours, cold = (), ()
    for st in source_types:
        rows = _rows(tables["SourceHours"], linkID=link, yearID=year, monthID=month,
                     sourceTypeID=st)
        if rows is not None and len(rows):
            values = _checked(rows, "SourceHours", "sourceHours", f"linkID {link}, sourceTypeID "
                              f"{st}", "be a number >= 0", lambda v: v >= 0)
            hours += tuple(zip([st] * len(rows), _ints(rows.ageID), _ints(rows.hourDayID),
                               values))
        rows = _rows(tables["OpModeDistribution"], linkID=link, sourceTypeID=st,
                     polProcessID=VENTING_POL_PROCESS, opModeID=COLD_SOAK)
        if rows is not None and len(rows):
            values = _checked(rows, "OpModeDistribution", "opModeFraction", f"linkID {link}, "
                              f"sourceTypeID {st}", "lie in 0..1", lambda v: (v >= 0) & (v <= 1))
            cold += tuple(zip([st] * len(rows), _ints(rows.hourDayID), values))
    if hours:
        sources["SourceHours"] = label
    if cold:
        sources["OpModeDistribution"] = label
    return MovesActivity(hours, cold) if hours or cold else None


def _cum_tvv_coeffs(table) -> pd.DataFrame | None:
    """The database's own cumTVVCoeffs rows of tank vapor venting (polProcessID 112), checked:
    MOVES' TVV and leak equation labels fleetsim evaluates (T0–T5, L0–L…), and values in range
    (fractions in 0..1, capacities, tank sizes and backpurge factors >= 0). None without the
    table or such rows: MOVES' shipped defaults then."""
    if table is None:
        return None
    rows = table[pd.to_numeric(table.polProcessID, errors="coerce") == TVV_POL_PROCESS]
    if rows.empty:
        return None
    out = rows.copy()
    for column in CUMTVVCOEFFS_COLUMNS:
        if column not in ("tvvEquation", "leakEquation"):
            out[column] = pd.to_numeric(out[column], errors="coerce")
    ranges = {"leakFraction": (0.0, 1.0), "leakFractionIM": (0.0, 1.0),
              "tankFillFraction": (0.0, 1.0), "backPurgeFactor": (0.0, 1.0),
              "averageCanisterCapacity": (0.0, None), "tankSize": (0.0, None)}
    for i, r in zip(rows.index, out.itertuples(index=False)):
        where = (f"regClassID {r.regClassID}, modelYearGroupID {r.modelYearGroupID}, "
                 f"ageGroupID {r.ageGroupID}")
        for label, known in (("tvvEquation", CURVES), ("leakEquation", LEAK_SHARES)):
            value = str(getattr(r, label)).strip()
            if value not in known:
                raise _bad("cumTVVCoeffs", f"{where}: {label} {value!r} is not one of MOVES' "
                                           f"labels fleetsim evaluates ({', '.join(known)})",
                           i + 2)
        for column, (low, high) in ranges.items():
            v = getattr(r, column)
            if column == "leakFractionIM" and v != v:
                continue  # MOVES' coalesce(leakFractionIM, leakFraction)
            if not (v == v and v >= low and (high is None or v <= high)):
                allowed = f"{low:g}..{high:g}" if high is not None else f">= {low:g}"
                raise _bad("cumTVVCoeffs", f"{where}: {column} must be {allowed}, got {v!r}",
                           i + 2)
    out["tvvEquation"] = out.tvvEquation.astype(str).str.strip()
    out["leakEquation"] = out.leakEquation.astype(str).str.strip()
    return out[list(CUMTVVCOEFFS_COLUMNS)].reset_index(drop=True)


#: MOVES' pollutant-process of tank vapor venting: THC (1) × fuel vapor venting (12).
TVV_POL_PROCESS = 112
#: MOVES' model years (its modelYearID range for fuel vapor venting).
MODEL_YEARS = (1950, 2060)


def _im_coverage(tables, county, year, source_types, sources, label) -> dict:
    """MOVES' IMAdjustFract of gasoline for each (source type, model year): TVV-1's
    ``Σ IMFactor × complianceFactor × 0.01`` over the county's IMCoverage rows of the year
    (polProcessID 112, useIMyn 'Y', fuel type 1, begModelYearID ≤ model year ≤ endModelYearID),
    each joined to IMFactor by inspectFreq, testStandardsID, source type, fuel type, the model
    year's IM model year group and its age's age group. A row no IMFactor matches adds nothing
    (MOVES' inner join). IMFactor: the database's, else MOVES' default (passenger cars only)."""
    coverage = tables["IMCoverage"]
    if coverage is None:
        sources["IMCoverage"] = "nowhere (the database has no IMCoverage: no I/M program)"
        return {}
    for i, r in zip(coverage.index, coverage.itertuples(index=False)):
        where = (f"sourceTypeID {r.sourceTypeID}, begModelYearID {r.begModelYearID}, "
                 f"endModelYearID {r.endModelYearID}")
        beg, end = pd.to_numeric(pd.Series([r.begModelYearID, r.endModelYearID]),
                                 errors="coerce")
        factor = pd.to_numeric(pd.Series([r.complianceFactor]), errors="coerce")[0]
        if not (beg == beg and end == end and beg <= end):
            raise _bad("IMCoverage", f"{where}: begModelYearID must be a model year <= "
                                     "endModelYearID", i + 2)
        if not (0.0 <= factor <= 100.0):
            raise _bad("IMCoverage", f"{where}: complianceFactor must be a percentage in "
                                     f"0..100, got {r.complianceFactor!r}", i + 2)
        if str(r.useIMyn).strip().upper() not in ("Y", "N"):
            raise _bad("IMCoverage", f"{where}: useIMyn must be Y or N, got {r.useIMyn!r}",
                       i + 2)
    mine = _rows(coverage, polProcessID=TVV_POL_PROCESS, countyID=county, yearID=year,
                 fuelTypeID=GASOLINE_TYPE)
    mine = mine[mine.useIMyn.astype(str).str.strip().str.upper() == "Y"]
    sources["IMCoverage"] = label
    factors = tables["IMFactor"]
    sources["IMFactor"] = label if factors is not None else DEFAULT
    if factors is None:
        factors = moves_table("imfactor.csv")
    groups = moves_table("immodelyeargroups.csv").set_index("modelYearID").IMModelYearGroupID
    factors = factors.apply(pd.to_numeric, errors="coerce")
    factors = factors[factors.polProcessID == TVV_POL_PROCESS].set_index(
        ["inspectFreq", "testStandardsID", "sourceTypeID", "fuelTypeID", "IMModelYearGroupID",
         "ageGroupID"]).IMFactor
    out = {}
    for st in source_types:
        programs = mine[pd.to_numeric(mine.sourceTypeID) == st]
        for my in range(max(MODEL_YEARS[0], year - 40), min(MODEL_YEARS[1], year) + 1):
            total = 0.0
            for r in programs.itertuples(index=False):
                if not int(r.begModelYearID) <= my <= int(r.endModelYearID):
                    continue
                key = (int(r.inspectFreq), int(r.testStandardsID), st, GASOLINE_TYPE,
                       int(groups[my]), age_group_of(year - my))
                if key in factors.index:
                    total += float(factors[key]) * float(r.complianceFactor) * 0.01
            if total > 0:
                out[(st, my)] = total
    return out


def _weather(db, tables, county, month, sources) -> ZoneWeather:
    """The county's zone's 24 hourly temperatures [°F] and humidities [%] of the month."""
    zone = county * 10  # MOVES' county zone convention, where the database has no Zone table
    if tables["Zone"] is not None:
        zones = _rows(tables["Zone"], countyID=county)
        ids = sorted(pd.to_numeric(zones.zoneID).astype(int).unique())
        if len(ids) > 1:
            raise _bad("Zone", f"countyID {county}: several zones ({', '.join(map(str, ids))}); "
                               "fleetsim takes a county of one zone")
        if ids:
            zone = ids[0]
    hours = tables["ZoneMonthHour"]
    if hours is None:
        sources["ZoneMonthHour"] = DEFAULT
        return zone_weather(county=str(county), month=month, key="moves.county")
    rows = _rows(hours, zoneID=zone, monthID=month)
    if rows.empty:
        raise FleetsimInputError(f"moves.month: ZoneMonthHour has no temperatures for zoneID "
                                 f"{zone} (county {county}), monthID {month}")
    by_hour = {}
    for i, r in zip(rows.index, rows.itertuples(index=False)):
        h, temp, rh = int(r.hourID), float(r.temperature), float(r.relHumidity)
        if not (1 <= h <= 24) or h in by_hour:
            raise _bad("ZoneMonthHour", f"zoneID {zone}, monthID {month}: hourID {h} "
                                        f"{'repeats' if h in by_hour else 'is not 1..24'}", i + 2)
        if not (-80.0 <= temp <= 150.0) or not (0.0 <= rh <= 100.0):
            raise _bad("ZoneMonthHour", f"zoneID {zone}, monthID {month}, hourID {h}: "
                                        f"temperature {temp:g} °F, relHumidity {rh:g} % (want "
                                        "a temperature in −80..150 °F, a humidity in 0..100 %)",
                       i + 2)
        by_hour[h] = (temp, rh)
    missing = [h for h in range(1, 25) if h not in by_hour]
    if missing:
        raise _bad("ZoneMonthHour", f"zoneID {zone}, monthID {month}: no hourID "
                                    f"{', '.join(map(str, missing[:5]))}")
    sources["ZoneMonthHour"] = db.label
    return ZoneWeather(zone, month, tuple(by_hour[h][0] for h in range(1, 25)),
                       tuple(by_hour[h][1] for h in range(1, 25)),
                       f"county {county:05d} zone {zone}, month {month}, {db.label}")


def _age_fractions(table, year, source_types) -> dict:
    out = {}
    for st in source_types:
        rows = _rows(table, sourceTypeID=st, yearID=year)
        if rows is None or rows.empty:
            continue
        fractions = pd.to_numeric(rows.ageFraction, errors="coerce").to_numpy(dtype=float)
        ages = pd.to_numeric(rows.ageID, errors="coerce").to_numpy(dtype=float)
        for i, (a, f) in enumerate(zip(ages, fractions)):
            if not (0 <= a <= 40 and a == int(a)) or not (0.0 <= f <= 1.0):
                raise _bad("SourceTypeAgeDistribution", f"sourceTypeID {st}, yearID {year}: "
                           f"ageID {a:g}, ageFraction {f:g} (want ageID 0..40, a fraction in "
                           "0..1)", int(rows.index[i]) + 2)
        total = float(fractions.sum())
        if abs(total - 1.0) > SHARE_TOLERANCE:
            raise _bad("SourceTypeAgeDistribution", f"sourceTypeID {st}, yearID {year}: "
                       f"ageFraction sums to {total:.6g}, not 1")
        out[st] = pd.DataFrame({"ageID": ages.astype(int), "ageFraction": fractions})
    return out


def _fuel_type_shares(table, source_types) -> dict:
    """MOVES' AVFT: each model year's fuel-type shares (fuelEngFraction summed by fuel)."""
    out = {}
    for st in source_types:
        rows = _rows(table, sourceTypeID=st)
        if rows is None or rows.empty:
            continue
        sums = rows.groupby(["modelYearID", "fuelTypeID"]).fuelEngFraction.sum()
        for my, part in sums.groupby(level=0):
            total = float(part.sum())
            if abs(total - 1.0) > SHARE_TOLERANCE:
                raise _bad("AVFT", f"sourceTypeID {st}, modelYearID {int(my)}: "
                                   f"fuelEngFraction sums to {total:.6g}, not 1")
            by_fuel = {int(f): float(v) for (_, f), v in part.items()}
            other = [f for f, v in by_fuel.items() if f not in FUEL_TYPES and v > 0]
            if other:
                raise _bad("AVFT", f"sourceTypeID {st}, modelYearID {int(my)}: fuelTypeID "
                                   f"{other[0]} has a share; fleetsim's light-duty fuel types "
                                   f"are {', '.join(map(str, FUEL_TYPES))}")
            # Every fuel type in FUEL_TYPES order, as fleet.fuel_shares gives them.
            out[(st, int(my))] = tuple((f, by_fuel.get(f, 0.0)) for f in FUEL_TYPES)
    return out


def _fuel(tables, county, year, month, sources, label) -> tuple | None:
    """The gasoline supply's formulations, (RVP [psi], ethanol [vol %], marketShare) each:
    FuelSupply × FuelFormulation of the county's fuel region, fuel year and month group
    (:func:`linear_average` is MOVES' average before weathering)."""
    supply, formulation = tables["FuelSupply"], tables["FuelFormulation"]
    if supply is None or formulation is None:
        return None
    fuel_year = _one(tables, "Year", "fuelYearID", yearID=year)
    fuel_year = int(fuel_year) if fuel_year is not None else year
    group = _one(tables, "MonthOfAnyYear", "monthGroupID", monthID=month)
    group = int(group) if group is not None else month
    region = _one(tables, "RegionCounty", "regionID", countyID=county, regionCodeID=1,
                  fuelYearID=fuel_year)
    if region is None:
        regions = pd.to_numeric(supply.fuelRegionID).unique()
        if len(regions) != 1:
            raise _bad("RegionCounty", f"countyID {county}, regionCodeID 1, fuelYearID "
                                       f"{fuel_year}: no fuel region, and FuelSupply holds "
                                       f"{len(regions)} regions")
        region = regions[0]
    rows = _rows(supply, fuelRegionID=int(region), fuelYearID=fuel_year, monthGroupID=group)
    key = f"fuelRegionID {int(region)}, fuelYearID {fuel_year}, monthGroupID {group}"
    if rows.empty:
        raise _bad("FuelSupply", f"{key}: no rows")
    joined = rows.merge(formulation, on="fuelFormulationID", how="left")
    unknown = joined[joined.fuelSubtypeID.isna()]
    if len(unknown):
        raise _bad("FuelSupply", f"{key}: fuelFormulationID "
                                 f"{int(unknown.fuelFormulationID.iloc[0])} is not in "
                                 "FuelFormulation")
    gasoline = joined[pd.to_numeric(joined.fuelSubtypeID) // 10 == GASOLINE_TYPE]
    if gasoline.empty:
        raise _bad("FuelSupply", f"{key}: no gasoline formulation (fuelSubtypeID 10–19)")
    share = pd.to_numeric(gasoline.marketShare, errors="coerce").to_numpy(dtype=float)
    total = float(share.sum())
    if not np.isfinite(total) or abs(total - 1.0) > SHARE_TOLERANCE:
        raise _bad("FuelSupply", f"{key}: the gasoline formulations' marketShare sums to "
                                 f"{total:.6g}, not 1")
    rvp = pd.to_numeric(gasoline.RVP).to_numpy(dtype=float)
    ethanol = pd.to_numeric(gasoline.ETOHVolume).fillna(0.0).to_numpy(dtype=float)
    sources["FuelSupply"] = sources["FuelFormulation"] = label
    return tuple(zip(rvp.tolist(), ethanol.tolist(), share.tolist()))


def linear_average(formulations) -> tuple[float, float]:
    """The supply's RVP [psi] and ethanol [vol %], each formulation weighted by its marketShare
    (MOVES' linearAverageRVP and tankAverageETOHVolume)."""
    share = np.array([s for _, _, s in formulations])
    total = float(share.sum())
    return (float(np.dot(share, [r for r, _, _ in formulations]) / total),
            float(np.dot(share, [e for _, e, _ in formulations]) / total))
