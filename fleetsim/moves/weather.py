"""MOVES' zone weather: ``[environment] moves_zone`` (zoneMonthHour, shipped in moves/data).

``moves_zone = { state = "AZ", month = 7 }`` (a two-letter code or a FIPS number) takes the 24
hourly temperatures of that state's zone (zoneID = FIPS × 10000) and month;
``moves_zone = { county = "17031", month = 8 }`` a county zone (zoneID = county FIPS × 10).
``ZoneWeather`` holds the values by hourID 1..24 (hourID h is the hour from h − 1 to h o'clock);
the scenario lays them on the run's clock so that instant t is hourID ((t − 1) mod 24) + 1's
(:func:`fleetsim.scenario.on_moves_clock`, docs/model.md §8). Relative humidity comes along as
information only.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from fleetsim.errors import FleetsimInputError
from fleetsim.moves.tables import moves_table

STATE_FIPS = {
    "AL": 1, "AK": 2, "AZ": 4, "AR": 5, "CA": 6, "CO": 8, "CT": 9, "DE": 10, "DC": 11, "FL": 12,
    "GA": 13, "HI": 15, "ID": 16, "IL": 17, "IN": 18, "IA": 19, "KS": 20, "KY": 21, "LA": 22,
    "ME": 23, "MD": 24, "MA": 25, "MI": 26, "MN": 27, "MS": 28, "MO": 29, "MT": 30, "NE": 31,
    "NV": 32, "NH": 33, "NJ": 34, "NM": 35, "NY": 36, "NC": 37, "ND": 38, "OH": 39, "OK": 40,
    "OR": 41, "PA": 42, "RI": 44, "SC": 45, "SD": 46, "TN": 47, "TX": 48, "UT": 49, "VT": 50,
    "VA": 51, "WA": 53, "WV": 54, "WI": 55, "WY": 56, "PR": 72, "VI": 78,
}
CODE_OF_FIPS = {v: k for k, v in STATE_FIPS.items()}


@dataclass(frozen=True)
class ZoneWeather:
    zone_id: int
    month: int
    temperature_f: tuple[float, ...]  # hourID 1..24
    relative_humidity_pct: tuple[float, ...]
    label: str
    #: MOVES' County.barometricPressure [inHg] of the zone's county (zoneID // 10: a county, or
    #: a state's own record FIPS × 1000), where the bundled County table has it
    pressure_inhg: float | None = None


def zone_month_hour() -> pd.DataFrame:
    return moves_table("zonemonthhour.csv")


def _state_fips(value, key: str) -> int:
    if isinstance(value, str) and value.strip().upper() in STATE_FIPS:
        return STATE_FIPS[value.strip().upper()]
    if isinstance(value, int | str) and not isinstance(value, bool) and str(value).isdigit() \
            and int(value) in CODE_OF_FIPS:
        return int(value)
    raise FleetsimInputError(f"{key}: a state's two-letter code or FIPS number; bundled: "
                             f"{', '.join(sorted(STATE_FIPS))}, got {value!r}")


def zone_weather(*, state=None, county=None, month, key: str = "environment.moves_zone"
                 ) -> ZoneWeather:
    """The 24 hourly temperatures and humidities of a bundled MOVES zone and month."""
    table = zone_month_hour()
    if (state is None) == (county is None):
        raise FleetsimInputError(f"{key}: give state (e.g. \"AZ\") or county (e.g. \"17031\"), "
                                 "and month")
    if state is not None:
        fips = _state_fips(state, f"{key}.state")
        zone, label = fips * 10000, f"{CODE_OF_FIPS[fips]} state zone {fips * 10000}"
    else:
        counties = sorted({z for z in table.zoneID.unique() if z % 10000})
        text = str(county).strip()
        zone = int(text) * 10 if text.isdigit() else -1
        if zone not in counties:
            raise FleetsimInputError(f"{key}.county: bundled county zones are "
                                     f"{', '.join(f'{z // 10:05d}' for z in counties)} (August "
                                     f"only), got {county!r}")
        label = f"county {zone // 10:05d} zone {zone}"
    months = sorted(table.loc[table.zoneID == zone, "monthID"].unique())
    if isinstance(month, bool) or not isinstance(month, int) or month not in months:
        raise FleetsimInputError(f"{key}.month: bundled months of {label}: "
                                 f"{', '.join(map(str, months))}, got {month!r}")
    rows = table[(table.zoneID == zone) & (table.monthID == month)].sort_values("hourID")
    return ZoneWeather(zone, month, tuple(rows.temperature.astype(float)),
                       tuple(rows.relHumidity.astype(float)), f"{label}, month {month}",
                       county_pressure_inhg(zone // 10))


def county_pressure_inhg(county_id: int) -> float | None:
    """MOVES' default County.barometricPressure [inHg] of a countyID (a state's own record is
    FIPS × 1000), or None where the bundled table has no such county."""
    counties = moves_table("county.csv")
    rows = counties.loc[counties.countyID == county_id, "barometricPressure"]
    return float(rows.iloc[0]) if len(rows) else None
