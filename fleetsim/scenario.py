"""Scenario files: TOML -> frozen, validated dataclasses.

Every error is a :class:`~fleetsim.errors.FleetsimInputError` with one line that names the key path
(``groups[0].canister_g``; array indices count from 0 like TOML's own arrays) and what is allowed.
Unknown keys are errors with a "did you mean" hint. ``scenarios/README.md`` documents every key.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import tomllib
from pathlib import Path
from typing import Any

from fleetsim.config import (
    DEFAULT_DAYS,
    DEFAULT_ENGINE,
    DEFAULT_PURGE_TIME_CONSTANT_MIN,
    DEFAULT_SEED,
    ENGINES,
    MOVES_WEIGHTS,
    WEEKDAYS,
    Activity,
    Aggregate,
    Analysis,
    Attribute,
    Canister,
    Distribution,
    Environment,
    Event,
    Fuel,
    Group,
    Output,
    Scenario,
    default,
)
from fleetsim.errors import (
    RELATIVE_HINT,
    FleetsimInputError,
    check_finite_sum,
    check_type,
    describe_range,
    input_file,
    out_of_range,
    warn,
)
from fleetsim.params.limits import (
    MAX_CANISTER_G,
    VEHICLE_ATTRIBUTES,
    attribute_bounds,
    check_plausible,
)
from fleetsim.params.wade_reddy import (
    ALTITUDE_PRESSURE_INHG,
    HIGH_ALTITUDE_PRESSURE_INHG,
    LOW_ALTITUDE_PRESSURE_INHG,
)
from fleetsim.physics.published import PUBLISHED_CURVES
from fleetsim.physics.vapor import (
    ETHANOL_WARN_PCT,
    PRESSURE_RANGE_INHG,
    RVP_RANGE_PSI,
    TEMP_RANGE_F,
)

TANK_TEMPERATURE_MODELS = ("ambient", "moves-cold-soak")
#: ``[fuel] tank_rvp``: the scenario's RVP in the tanks, or MOVES' in-tank rule (moves/tank_fuel.py)
TANK_RVP_RULES = ("scenario", "moves")
DIURNAL_SHAPES = ("sine", "triangle")
BACKPURGE_RULES = ("nightly", "drop")
AGGREGATE_CONVENTIONS = ("fleetsim", "moves")
DISTRIBUTIONS = {
    "normal": ("mean", "sd"),
    "lognormal": ("mean", "sd"),
    "uniform": ("low", "high"),
    "empirical": ("values",),
}
#: Every key a distribution's table can take: its kind, every kind's parameters, bounds.
DISTRIBUTION_KEYS = ("dist", "weights", "min", "max",
                     *dict.fromkeys(p for ps in DISTRIBUTIONS.values() for p in ps))
#: Every key an [[events]] table can take.
EVENT_KEYS = ("type", "hours", "purge_fraction")
#: The longest timeline: ten years of days, and of hours (``days``, ``[[events]] hours``).
MAX_DAYS = 3650
MAX_HOURS = 24 * MAX_DAYS
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_-]+\Z")

#: Vehicle attributes a group may give as a number or a distribution: (low, high, low_open).
#: Upper bounds: :mod:`fleetsim.params.limits`.
MAX_VEHICLES = 10**9  # ~80 GB of vehicle_daily for a 5-day run: beyond one run's reach
TABLE_SUFFIXES = (".csv", ".parquet")


# ------------------------------------------------------------------------------------------------
# Reading helpers


class _Table:
    """A TOML table with its key path; hands out typed values and rejects unknown keys."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, dict):
            raise FleetsimInputError(f"{path}: must be a table, got {type(data).__name__}")
        self.data, self.path, self.used, self.asked = data, path, set(), set()
        self.known: tuple | None = None  # every key the table takes, once :meth:`expect` said

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def has(self, name: str) -> bool:
        self.asked.add(name)  # a key this table knows, even when it is absent
        return name in self.data

    def expect(self, known) -> None:
        """Reject at once any key not in ``known`` (every key this table can take), so that a
        typo is named before an error it causes (``tank_gall``: "tank_gal required")."""
        self.known = tuple(known)
        self._reject([name for name in self.data if name not in known], known)

    def raw(self, name: str, default=None):
        self.used.add(name)
        return self.data.get(name, default)

    def required(self, name: str, what: str) -> FleetsimInputError:
        """The error for a missing key ``name``, whose allowed values are ``what``; but first a
        key of this table that is not known and reads like ``name`` (``sdev`` for ``sd``): the
        typo is named, not the key it hides."""
        self.asked.add(name)
        if self.known is not None:  # else a key not read yet could look unknown
            self._reject([k for k in self.data if k not in self.known], self.known)
        sep = " " if what.startswith(("with", "for ")) else ", "  # "required without a table"
        return FleetsimInputError(f"{self.key(name)}: required{sep}{what}")

    def number(self, name, default=None, *, low=None, high=None, low_open=False, high_open=False,
               required=False) -> float | None:
        if name not in self.data:
            if required:
                raise self.required(name, describe_range(low, high, low_open, high_open))
            self.used.add(name)
            return default
        return check_number(self.key(name), self.raw(name), low, high, low_open, high_open)

    def integer(self, name, default=None, *, low=None, high=None) -> int:
        if name not in self.data:
            self.used.add(name)
            return default
        value = self.raw(name)
        if isinstance(value, bool) or not isinstance(value, int):
            raise FleetsimInputError(f"{self.key(name)}: must be a whole number, got {value!r}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise FleetsimInputError(f"{self.key(name)}: must be a whole number in "
                                     f"[{low}, {high if high is not None else '∞'}], got {value}")
        return value

    def string(self, name, default=None, *, choices=None) -> str:
        if name not in self.data:
            self.used.add(name)
            return default
        value = self.raw(name)
        if not isinstance(value, str):
            raise FleetsimInputError(f"{self.key(name)}: must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise FleetsimInputError(f"{self.key(name)}: must be one of "
                                     f"{', '.join(map(repr, choices))}, got {value!r}")
        return value

    def boolean(self, name, default=False) -> bool:
        if name not in self.data:
            self.used.add(name)
            return default
        value = self.raw(name)
        if not isinstance(value, bool):
            raise FleetsimInputError(f"{self.key(name)}: must be true or false, got {value!r}")
        return value

    def finish(self) -> None:
        """Reject keys nobody asked for, with the nearest known key as a hint."""
        self._reject([name for name in self.data if name not in self.used],
                     self.used | self.asked)

    def _reject(self, unknown: list, known) -> None:
        if unknown:
            name = unknown[0]
            hint = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
            suggestion = f" (did you mean {hint[0]!r}?)" if hint else ""
            allowed = ", ".join(sorted(known))
            raise FleetsimInputError(f"{self.key(name)}: unknown key{suggestion}; "
                                     f"allowed here: {allowed}")


def check_number(key, value, low=None, high=None, low_open=False, high_open=False) -> float:
    """One finite number inside a range, or a one-line error naming ``key``."""
    wanted = describe_range(low, high, low_open, high_open)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FleetsimInputError(f"{key}: must be {wanted}, got {value!r}")
    value = float(value)
    if out_of_range(value, low, high, low_open, high_open):
        raise FleetsimInputError(f"{key}: must be {wanted}, got {value:g}")
    return value


# ------------------------------------------------------------------------------------------------
# Sections


#: The three mutually exclusive ways to give the temperatures (else a [moves] database's zone).
TEMPERATURE_KEYS = ("ambient_f", "diurnal", "moves_zone")
ENVIRONMENT_KEYS = (*TEMPERATURE_KEYS, "pressure_inhg", "altitude", "tank_temperature")
ACTIVITY_KEYS = ("trips", "source", "first_day", "purge_time_constant_min", "spin_up_days")
#: moves-sample's default spin-up: a week, so a car parked five days and more (MOVES' last soak
#: day) arrives with the load of the days it has been parked (docs/model.md §8).
DEFAULT_SPIN_UP_DAYS = 7
MAX_SPIN_UP_DAYS = 60


def _environment(t: _Table, county=None) -> Environment:
    t.expect(ENVIRONMENT_KEYS)
    if t.has("pressure_inhg") and t.has("altitude"):
        raise FleetsimInputError(f"{t.key('altitude')}: give pressure_inhg or altitude, not both")
    altitude = t.string("altitude", None, choices=tuple(ALTITUDE_PRESSURE_INHG))
    pressure = t.number("pressure_inhg", LOW_ALTITUDE_PRESSURE_INHG,
                        low=PRESSURE_RANGE_INHG[0], high=PRESSURE_RANGE_INHG[1])
    if altitude is not None:
        pressure = ALTITUDE_PRESSURE_INHG[altitude]
    elif county is not None and county.pressure_inhg is not None and not t.has("pressure_inhg"):
        pressure = check_number("moves.database: County.barometricPressure",
                                county.pressure_inhg, *PRESSURE_RANGE_INHG)
    elif not (HIGH_ALTITUDE_PRESSURE_INHG <= pressure <= LOW_ALTITUDE_PRESSURE_INHG):
        warn(f"environment.pressure_inhg: {pressure:g} inHg is outside MOVES' "
             f"{HIGH_ALTITUDE_PRESSURE_INHG:g}–{LOW_ALTITUDE_PRESSURE_INHG:g} inHg, so "
             "Wade–Reddy is extrapolated (29.92 inHg gives about 9 % less TVG); for sea level "
             'give altitude = "low" (29.069 inHg)')
    given = [k for k in TEMPERATURE_KEYS if t.has(k)]
    if len(given) != 1 and (given or county is None):
        raise FleetsimInputError(f"{t.key(given[1] if len(given) > 1 else 'ambient_f')}: give "
                                 "exactly one of ambient_f (hourly °F, 24·n values), diurnal = "
                                 "{min_f, max_f, shape} or moves_zone = {state | county, month}")
    humidity = zone_label = None
    weather = None if given else county.weather  # none given: the [moves] county's zone
    if t.has("moves_zone"):
        from fleetsim.moves.weather import zone_weather

        z = _Table(t.raw("moves_zone"), t.key("moves_zone"))
        z.expect(("state", "county", "month"))
        weather = zone_weather(state=z.raw("state"), county=z.raw("county"),
                               month=z.raw("month"), key=z.path)
        z.finish()
    if (weather is not None and weather.pressure_inhg is not None and altitude is None
            and not t.has("pressure_inhg")
            and (county is None or county.pressure_inhg is None)):
        # MOVES runs a zone at its county's barometric pressure (County, docs/conventions.md).
        pressure = check_number(f"{t.key('moves_zone') if t.has('moves_zone') else 'moves'}: "
                                "County.barometricPressure", weather.pressure_inhg,
                                *PRESSURE_RANGE_INHG)
    if weather is not None:
        # MOVES' clock (docs/model.md §8): instant t carries hourID ((t − 1) mod 24) + 1, so the
        # profile starts at instant 0 with hourID 24 and step t is hourID t's hour.
        ambient, humidity, zone_label = (on_moves_clock(weather.temperature_f),
                                         on_moves_clock(weather.relative_humidity_pct),
                                         weather.label)
    elif t.has("ambient_f"):
        values = t.raw("ambient_f")
        key = t.key("ambient_f")
        if not isinstance(values, list) or not values or len(values) % 24:
            n = len(values) if isinstance(values, list) else type(values).__name__
            raise FleetsimInputError(f"{key}: must be a list of 24·n hourly temperatures, got {n}")
        ambient = tuple(check_number(f"{key}[{i}]", v, *TEMP_RANGE_F) for i, v in enumerate(values))
    else:
        d = _Table(t.raw("diurnal"), t.key("diurnal"))
        d.expect(("min_f", "max_f", "shape"))
        low = d.number("min_f", required=True, low=TEMP_RANGE_F[0], high=TEMP_RANGE_F[1])
        high = d.number("max_f", required=True, low=TEMP_RANGE_F[0], high=TEMP_RANGE_F[1])
        shape = d.string("shape", "sine", choices=DIURNAL_SHAPES)
        d.finish()
        if high < low:
            raise FleetsimInputError(f"{d.key('max_f')}: must be >= min_f ({low:g}), got {high:g}")
        ambient = diurnal_profile(low, high, shape)
    model = t.string("tank_temperature", default(Environment, "tank_temperature"),
                     choices=TANK_TEMPERATURE_MODELS)
    t.finish()
    return Environment(pressure_inhg=pressure, ambient_f=ambient, tank_temperature=model,
                       relative_humidity_pct=humidity, moves_zone=zone_label,
                       month=(weather.month if weather is not None
                              else county.month if county is not None else None),
                       moves_zone_id=weather.zone_id if weather is not None else None)


def on_moves_clock(values_by_hour_id: tuple[float, ...]) -> tuple[float, ...]:
    """A zone's 24 values by hourID 1..24 laid on the run's instants 0..23: instant 0 takes
    hourID 24, instant k (k = 1..23) hourID k (docs/model.md §8, MOVES' clock)."""
    return (values_by_hour_id[-1], *values_by_hour_id[:-1])


def diurnal_profile(min_f: float, max_f: float, shape: str) -> tuple[float, ...]:
    """24 hourly temperatures [°F], minimum at hour 0 and maximum at hour 12.

    ``sine``: ``min + (max − min)·(1 − cos(2π·h/24))/2``; ``triangle``: linear up for 12 hours,
    linear down for 12.
    """
    span = max_f - min_f
    if shape == "sine":
        return tuple(min_f + span * (1 - math.cos(2 * math.pi * h / 24)) / 2 for h in range(24))
    return tuple(min_f + span * (1 - abs(h - 12) / 12) for h in range(24))


def _events(raw, days: int) -> tuple[Event, ...]:
    if raw is None:
        return (Event("park", 24 * days),)
    if not isinstance(raw, list) or not raw:
        raise FleetsimInputError("events: must be a non-empty array of [[events]] tables")
    events = []
    for i, item in enumerate(raw):
        t = _Table(item, f"events[{i}]")
        kind = t.string("type", None, choices=("park", "drive"))
        t.expect(EVENT_KEYS)
        if kind is None:
            raise t.required("type", "one of 'park', 'drive'")
        if kind == "park":
            hours = t.integer("hours", None, low=1, high=MAX_HOURS)
            if hours is None:
                raise t.required("hours", "a whole number >= 1 for a park")
            events.append(Event("park", hours))
        else:
            if i == 0:
                raise FleetsimInputError("events[0].type: the timeline must start with a park, "
                                         "got 'drive'")
            purge = t.number("purge_fraction", required=True, low=0.0, high=1.0)
            events.append(Event("drive", t.integer("hours", 0, low=0, high=MAX_HOURS), purge))
        t.finish()
    total = sum(e.hours for e in events)
    if total > MAX_HOURS:
        raise FleetsimInputError(f"events: {total:,} hours in all; a timeline is at most "
                                 f"{MAX_HOURS:,} hours ({MAX_DAYS} days)")
    return tuple(events)


def _attribute(key: str, value, name: str) -> Attribute:
    bounds = attribute_bounds(name)
    if not isinstance(value, dict):
        number = check_number(key, value, **bounds)
        check_plausible(key, number, name)
        if name == "ethanol_pct":
            check_ethanol(key, number)
        return number
    t = _Table(value, key)
    t.expect(DISTRIBUTION_KEYS)
    dist = t.string("dist", None, choices=tuple(DISTRIBUTIONS))
    if dist is None:
        raise t.required("dist", f"one of {', '.join(DISTRIBUTIONS)}")
    params: list[tuple[str, Any]] = []
    if dist == "empirical":
        values = t.raw("values")
        if not isinstance(values, list) or not values:
            raise FleetsimInputError(f"{key}.values: must be a non-empty list of numbers")
        vals = tuple(check_number(f"{key}.values[{i}]", v, **bounds) for i, v in enumerate(values))
        params.append(("values", vals))
        if t.has("weights"):
            weights = t.raw("weights")
            if not isinstance(weights, list) or len(weights) != len(vals):
                raise FleetsimInputError(f"{key}.weights: must be a list as long as values "
                                         f"({len(vals)})")
            ws = tuple(check_number(f"{key}.weights[{i}]", w, low=0.0)
                       for i, w in enumerate(weights))
            if sum(ws) <= 0:
                raise FleetsimInputError(f"{key}.weights: must not all be 0")
            check_finite_sum(f"{key}.weights", ws)
            params.append(("weights", ws))
    else:
        for p in DISTRIBUTIONS[dist]:
            positive = p == "sd"
            params.append((p, t.number(p, required=True, low=0.0 if positive else None,
                                       low_open=positive and dist == "lognormal")))
        if dist == "uniform" and params[1][1] < params[0][1]:
            raise FleetsimInputError(f"{key}.high: must be >= low ({params[0][1]:g})")
        if dist == "lognormal" and params[0][1] <= 0:
            raise FleetsimInputError(f"{key}.mean: must be > 0 for a lognormal, "
                                     f"got {params[0][1]:g}")
        if dist == "lognormal" and params[1][1] > 1e6 * params[0][1]:  # its σ² overflows
            raise FleetsimInputError(f"{key}.sd: must be at most 10^6 × mean for a lognormal "
                                     f"(mean {params[0][1]:g}), got {params[1][1]:g}")
    lo = t.number("min", None, **{k: v for k, v in bounds.items()})
    hi = t.number("max", None, **{k: v for k, v in bounds.items()})
    if lo is not None and hi is not None and hi < lo:
        raise FleetsimInputError(f"{key}.max: must be >= min ({lo:g}), got {hi:g}")
    t.finish()
    return Distribution(dist, tuple(params), lo, hi)


#: Every key a [[groups]] table can take, and every top-level table of a scenario file.
GROUP_KEYS = ("name", "weight", "vehicles", "population", "table", "tank_canister_correlation",
              "published_curve", "published_capacity_g", "average_capacity_g", "moves_fleet",
              *VEHICLE_ATTRIBUTES)
TOP_KEYS = ("scenario", "moves", "environment", "fuel", "canister", "events", "activity", "groups",
            "aggregate", "output", "analysis")


def _group(t: _Table, base_dir: Path, moves_year: int | None = None) -> Group:
    t.expect(GROUP_KEYS)
    name = t.string("name", None)
    if name is None:
        raise t.required("name", "letters, digits, '-' and '_'")
    if not NAME_PATTERN.match(name):
        raise FleetsimInputError(f"{t.key('name')}: required, letters, digits, '-' and '_', "
                                 f"got {name!r}")
    if t.has("weight") and t.raw("weight") == 0 and not isinstance(t.raw("weight"), bool):
        raise FleetsimInputError(f"{t.key('weight')}: must be > 0; a group of weight 0 would "
                                 "contribute nothing, so remove the group instead")
    weight = t.number("weight", 1.0, low=0.0, low_open=True)  # every group counts alike
    correlation = t.number("tank_canister_correlation",
                           default(Group, "tank_canister_correlation"), low=-1.0, high=1.0)
    table = None
    if t.has("table"):
        rel = t.string("table")
        table = input_file(t.key("table"), base_dir / rel, TABLE_SUFFIXES, written=rel,
                           hint=RELATIVE_HINT)
    published = t.string("published_curve", None, choices=tuple(PUBLISHED_CURVES))
    # A capacity, like a canister's: > 0 and no larger than any canister (MAX_CANISTER_G).
    published_capacity = t.number("published_capacity_g", None, low=0.0, low_open=True,
                                  high=MAX_CANISTER_G)
    average_capacity = t.number("average_capacity_g", None, low=0.0, low_open=True,
                                high=MAX_CANISTER_G)
    attributes = []
    for attr in VEHICLE_ATTRIBUTES:
        if t.has(attr):
            attributes.append((attr, _attribute(t.key(attr), t.raw(attr), attr)))
    moves_fleet = None
    if t.has("moves_fleet"):
        if table is not None:
            raise FleetsimInputError(f"{t.key('moves_fleet')}: give moves_fleet (MOVES' default "
                                     "fleet) or a table, not both")
        m = _Table(t.raw("moves_fleet"), t.key("moves_fleet"))
        m.expect(("source_type", "year", "im_coverage"))
        moves_fleet = (m.integer("source_type", None), m.integer("year", moves_year),
                       m.number("im_coverage", None, low=0.0, high=1.0))
        m.finish()
        if None in moves_fleet[:2]:
            raise m.required("source_type" if moves_fleet[0] is None else "year",
                             "e.g. moves_fleet = { source_type = 21, year = 2020 } (or [moves] "
                             "year)")
        vehicles = t.integer("vehicles", None, low=1, high=MAX_VEHICLES)
        if vehicles is None:
            raise t.required("vehicles", "a whole number >= 1")
    elif table is None:
        vehicles = t.integer("vehicles", None, low=1, high=MAX_VEHICLES)
        if vehicles is None:
            raise t.required("vehicles", "without a table, a whole number >= 1")
        names = dict(attributes)
        if "canister_g" not in names:
            raise t.required("canister_g", "without a table, a number >= 0 or a distribution")
        if "tank_gal" not in names and "headspace_gal" not in names:
            raise t.required("tank_gal", "without a table (or give headspace_gal)")
    else:
        vehicles = 0  # counted when the table is read
    population = t.number("population", None, low=0.0, low_open=True, high=1e12)
    t.finish()
    if table is not None:
        for attr, spec in attributes:
            if isinstance(spec, Distribution):
                raise FleetsimInputError(f"{t.key(attr)}: a table group takes plain numbers only "
                                         "(its table holds the per-vehicle values)")
    return Group(name=name, weight=weight, vehicles=vehicles, attributes=tuple(attributes),
                 table=table, tank_canister_correlation=correlation, published_curve=published,
                 published_capacity_g=published_capacity, average_capacity_g=average_capacity,
                 moves_fleet=moves_fleet, population=population)


MOVES_KEYS = ("database", "county", "year", "month")


def _moves(top: _Table, base_dir: Path):
    """``[moves]``: a MOVES database's inputs for one county, year and month
    (:func:`fleetsim.moves.county.county_inputs`), or None without the section."""
    if not top.has("moves"):
        return None
    from fleetsim.moves.county import county_inputs
    from fleetsim.moves.database import open_database

    m = _Table(top.raw("moves"), "moves")
    m.expect(MOVES_KEYS)
    location = m.string("database", None)
    if not location:
        raise m.required("database", "an SQLAlchemy URL (mariadb+pymysql://user@host/db) or a "
                                     "folder of MOVES tables (CSV)")
    county = m.integer("county", None, low=1001, high=99999)
    year = m.integer("year", None, low=1990, high=2060)
    month = m.integer("month", None, low=1, high=12)
    for name, value in (("county", county), ("year", year), ("month", month)):
        if value is None:
            raise m.required(name, {"county": "MOVES countyID, e.g. 26161",
                                    "year": "MOVES calendar year, e.g. 2020",
                                    "month": "1..12"}[name])
    m.finish()
    source_types = sorted({g["moves_fleet"].get("source_type") for g in top.raw("groups") or []
                           if isinstance(g, dict) and isinstance(g.get("moves_fleet"), dict)
                           and isinstance(g["moves_fleet"].get("source_type"), int)})
    return county_inputs(open_database(location, base_dir), county, year, month, source_types)


def _moves_sources(county, data: dict) -> tuple[tuple[str, str], ...]:
    """Each MOVES table's source; the scenario's own sections where they override it."""
    if county is None:
        return ()
    sources = dict(county.sources)
    environment = data.get("environment") or {}
    if any(k in environment for k in TEMPERATURE_KEYS):
        sources["ZoneMonthHour"] = "the scenario's [environment]"
    if "pressure_inhg" in environment or "altitude" in environment:
        sources["County"] = "the scenario's [environment] pressure"
    if "rvp_psi" in (data.get("fuel") or {}):
        sources["FuelSupply"] = sources["FuelFormulation"] = "the scenario's [fuel]"
    return tuple(sorted(sources.items()))


def _expand_moves_fleets(groups: tuple[Group, ...], seed: int, county=None
                         ) -> tuple[Group, ...]:
    """Each moves_fleet group becomes one group per model year (fleetsim/moves/fleet.py); a
    county database's inputs apply to the groups of its calendar year."""
    if not any(g.moves_fleet for g in groups):
        return groups
    from fleetsim.moves.fleet import expand

    out = []
    for i, g in enumerate(groups):
        if g.moves_fleet:
            mine = county if county is not None and g.moves_fleet[1] == county.year else None
            out += expand(g, i, seed, *g.moves_fleet, key=f"groups[{i}].moves_fleet",
                          county=mine)
        else:
            out.append(g)
    return tuple(out)


ACTIVITY_SOURCES = ("moves-sample",)


def _activity(t: _Table, base_dir: Path) -> Activity:
    t.expect(ACTIVITY_KEYS)
    if t.has("trips") == t.has("source"):
        raise FleetsimInputError("activity.trips: give exactly one of trips (a trip table) or "
                                 "source = 'moves-sample'")
    trips = None
    if t.has("trips"):
        rel = t.string("trips")
        trips = input_file("activity.trips", base_dir / rel, (".csv",), written=rel,
                           hint=RELATIVE_HINT)
    source = t.string("source", None, choices=ACTIVITY_SOURCES)
    first_day = t.string("first_day", default(Activity, "first_day"), choices=WEEKDAYS)
    tau = t.number("purge_time_constant_min", DEFAULT_PURGE_TIME_CONSTANT_MIN, low=0.0,
                   low_open=True, high=100_000.0)
    if t.has("spin_up_days") and source is None:
        raise FleetsimInputError(f"{t.key('spin_up_days')}: only with source = 'moves-sample' "
                                 "(a trip table gives the days it has)")
    spin_up = t.integer("spin_up_days", DEFAULT_SPIN_UP_DAYS if source else 0, low=0,
                        high=MAX_SPIN_UP_DAYS)
    t.finish()
    return Activity(trips=trips, source=source, first_day=first_day,
                    purge_time_constant_min=tau, spin_up_days=spin_up)


def parse_scenario(text: str, base_dir: Path = Path(".")) -> Scenario:
    """Parse and validate scenario TOML text (paths resolve against ``base_dir``)."""
    check_type("text", text, str, "the scenario's TOML text (a str)")
    check_type("base_dir", base_dir, (str, os.PathLike), "a path (str or os.PathLike)")
    base_dir = Path(base_dir)
    return scenario_from_data(read_toml(text, "scenario"), text, base_dir)


def read_toml(text: str, what: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FleetsimInputError(f"{what}: not valid TOML: {exc}") from None


def check_ethanol(key: str, ethanol_pct: float) -> None:
    """Warn, naming ``key``, of an ethanol share past E15: MOVES' Wade–Reddy coefficients stop
    at E10, so the blend is computed as E10 (docs/model.md §1)."""
    if ethanol_pct > ETHANOL_WARN_PCT:
        warn(f"{key}: {ethanol_pct:g} % is above E{ETHANOL_WARN_PCT:g}; MOVES' Wade–Reddy "
             "coefficients stop at E10, so the blend is treated as E10")


def _fuel(f: _Table, county, ambient_f) -> Fuel:
    """``[fuel]``, or a ``[moves]`` database's supply; with ``tank_rvp = "moves"`` MOVES'
    in-tank RVP of it at the run's ambient temperatures ``ambient_f`` [°F]."""
    f.expect(("rvp_psi", "ethanol_pct", "tank_rvp"))
    rule = f.string("tank_rvp", default(Fuel, "tank_rvp"), choices=TANK_RVP_RULES)
    if county is not None and county.fuel is not None and not f.has("rvp_psi"):
        from fleetsim.moves.county import linear_average

        formulations = county.fuel
        rvp, ethanol = linear_average(formulations)
        f.finish()
        fuel = Fuel(check_number("moves.database: FuelSupply × FuelFormulation RVP", rvp,
                                 *RVP_RANGE_PSI),
                    check_number("moves.database: FuelSupply × FuelFormulation ETOHVolume",
                                 ethanol, 0.0, 100.0))
    else:
        fuel = Fuel(f.number("rvp_psi", required=True, low=RVP_RANGE_PSI[0],
                             high=RVP_RANGE_PSI[1]),
                    f.number("ethanol_pct", default(Fuel, "ethanol_pct"), low=0.0, high=100.0))
        f.finish()
        check_ethanol(f.key("ethanol_pct"), fuel.ethanol_pct)
        formulations = ((fuel.rvp_psi, fuel.ethanol_pct, 1.0),)
    if rule == "scenario":
        return fuel
    from fleetsim.moves.tank_fuel import average_tank_gasoline

    rvp, ethanol = average_tank_gasoline(formulations, ambient_f)
    if not RVP_RANGE_PSI[0] <= rvp <= RVP_RANGE_PSI[1]:
        raise FleetsimInputError(
            f"{f.key('tank_rvp')}: MOVES' in-tank RVP of this fuel at these temperatures is "
            f"{rvp:.4g} psi, outside {RVP_RANGE_PSI[0]:g}–{RVP_RANGE_PSI[1]:g} psi (the vapor "
            f"equation's range); give a higher rvp_psi or tank_rvp = \"scenario\"")
    return Fuel(rvp, ethanol, tank_rvp=rule, market_rvp_psi=fuel.rvp_psi)


def _canister(c: _Table) -> Canister:
    c.expect(("backpurge_fraction", "backpurge_reference_drop_f", "initial_load_g",
              "backpurge_rule"))
    rule = c.string("backpurge_rule", default(Canister, "backpurge_rule"), choices=BACKPURGE_RULES)
    reference = c.number("backpurge_reference_drop_f", None, low=0.0, low_open=True, high=180.0)
    if rule == "drop" and reference is None:
        raise c.required("backpurge_reference_drop_f", "with backpurge_rule = 'drop', the "
                         "cooling (°F) that removes backpurge_fraction of the load (40 for the "
                         "E77 tests' 35 %)")
    if rule != "drop" and reference is not None:
        raise FleetsimInputError("canister.backpurge_reference_drop_f: only used with "
                                 "backpurge_rule = 'drop'; the 'nightly' rule takes each day's "
                                 "own drops (docs/model.md §3)")
    canister = Canister(
        backpurge_fraction=c.number("backpurge_fraction", default(Canister, "backpurge_fraction"),
                                    low=0.0, high=1.0),
        initial_load_g=c.number("initial_load_g", default(Canister, "initial_load_g"), low=0.0,
                                high=MAX_CANISTER_G),
        backpurge_reference_drop_f=reference, backpurge_rule=rule,
    )
    c.finish()
    return canister


def _aggregate(a: _Table) -> Aggregate:
    a.expect(("published_capacity_g", "convention", "published_curve", "moves_weights"))
    aggregate = Aggregate(
        published_curve=a.string("published_curve", None, choices=tuple(PUBLISHED_CURVES)),
        published_capacity_g=a.number("published_capacity_g", None, low=0.0, low_open=True,
                                      high=MAX_CANISTER_G),
        convention=a.string("convention", default(Aggregate, "convention"),
                            choices=AGGREGATE_CONVENTIONS),
        moves_weights=a.string("moves_weights", default(Aggregate, "moves_weights"),
                               choices=MOVES_WEIGHTS),
    )
    a.finish()
    return aggregate


def _output(o: _Table) -> Output:
    o.expect(("hourly_vehicles", "chunk_size", "trace_vehicles"))
    output = Output(hourly_vehicles=o.boolean("hourly_vehicles",
                                              default(Output, "hourly_vehicles")),
                    trace_vehicles=o.integer("trace_vehicles", default(Output, "trace_vehicles"),
                                             low=0, high=100_000),
                    chunk_size=o.integer("chunk_size", None, low=1))
    o.finish()
    return output


def _analysis(an: _Table) -> Analysis:
    an.expect(("fits", "bootstrap", "curve_points", "curve_max_tvg_g", "fit_curve"))
    # A grid must reach past the knee to say anything; 1 g is far below any canister.
    analysis = Analysis(curve_max_tvg_g=an.number("curve_max_tvg_g", None, low=1.0,
                                                  high=100 * MAX_CANISTER_G),
                        curve_points=an.integer("curve_points",
                                                default(Analysis, "curve_points"), low=10,
                                                high=100_000),
                        fit_curve=an.string("fit_curve", default(Analysis, "fit_curve"),
                                            choices=("weighted", "normalized")),
                        bootstrap=an.integer("bootstrap", default(Analysis, "bootstrap"), low=0,
                                             high=10_000),
                        fits=an.boolean("fits", default(Analysis, "fits")))
    if analysis.bootstrap == 1:
        raise FleetsimInputError("analysis.bootstrap: 0 (off) or at least 2 resamples "
                                 "(200 gives steady 5–95 % bands), got 1")
    an.finish()
    return analysis


def scenario_from_data(data: dict, source_text: str, base_dir: Path = Path(".")) -> Scenario:
    """Validate a scenario given as parsed TOML data; ``source_text`` is what gets hashed."""
    top = _Table(data, "")
    top.expect(TOP_KEYS)
    s = _Table(top.raw("scenario", {}), "scenario")
    s.expect(("name", "description", "seed", "engine", "days"))
    name = s.string("name", None)
    if name is None:
        raise s.required("name", "letters, digits, '-' and '_'")
    if not NAME_PATTERN.match(name):
        raise FleetsimInputError(f"scenario.name: required, letters, digits, '-' and '_', "
                                 f"got {name!r}")
    description = s.string("description", "")
    seed = s.integer("seed", DEFAULT_SEED, low=0)
    engine = s.string("engine", DEFAULT_ENGINE, choices=ENGINES)
    days = s.integer("days", DEFAULT_DAYS, low=1, high=MAX_DAYS)
    s.finish()

    county = _moves(top, base_dir)
    environment = _environment(_Table(top.raw("environment", {}), "environment"), county)
    fuel = _fuel(_Table(top.raw("fuel", {}), "fuel"), county, environment.ambient_f)
    canister = _canister(_Table(top.raw("canister", {}), "canister"))
    events = _events(top.raw("events"), days)
    activity = None
    if top.has("activity"):
        if top.has("events"):
            raise FleetsimInputError("activity: give [activity] (each vehicle its own trips) or "
                                     "fleet-wide [[events]], not both")
        activity = _activity(_Table(top.raw("activity"), "activity"), base_dir)

    raw_groups = top.raw("groups")
    if not isinstance(raw_groups, list) or not raw_groups:
        raise FleetsimInputError("groups: the fleet is empty; give at least one [[groups]] table")
    groups = tuple(_group(_Table(g, f"groups[{i}]"), base_dir,
                          county.year if county is not None else None)
                   for i, g in enumerate(raw_groups))
    check_finite_sum("groups[*].weight", [g.weight for g in groups])
    groups = _expand_moves_fleets(groups, seed, county)
    seen = set()
    for i, g in enumerate(groups):
        if g.name in seen:
            raise FleetsimInputError(f"groups[{i}].name: must be unique, {g.name!r} repeats")
        seen.add(g.name)
    if sum(g.vehicles for g in groups) > MAX_VEHICLES:
        raise FleetsimInputError(f"groups: {sum(g.vehicles for g in groups):,} vehicles in all; "
                                 f"at most {MAX_VEHICLES:,} per run (split it into runs)")

    aggregate = _aggregate(_Table(top.raw("aggregate", {}), "aggregate"))
    output = _output(_Table(top.raw("output", {}), "output"))
    analysis = _analysis(_Table(top.raw("analysis", {}), "analysis"))
    top.finish()
    return Scenario(name=name, description=description, seed=seed, engine=engine,
                    environment=environment, fuel=fuel, canister=canister, events=events,
                    groups=groups, aggregate=aggregate, output=output, analysis=analysis,
                    activity=activity, source_text=source_text, base_dir=base_dir,
                    moves_database=county.label if county is not None else None,
                    moves_inputs=_moves_sources(county, data),
                    moves_activity=county.activity if county is not None else None)


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file; vehicle tables are checked when the fleet is built."""
    check_type("path", path, (str, os.PathLike), "the path of a scenario file (str or "
               "os.PathLike)")
    path = input_file("scenario", path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FleetsimInputError(f"scenario: cannot read {path}: {exc}") from None
    scenario = parse_scenario(text, base_dir=path.resolve().parent)
    return dataclasses.replace(scenario, path=path.resolve())
