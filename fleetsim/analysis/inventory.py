"""Inventories: what the real fleet vents, in kg per day and per month.

A group that gives a population (``[[groups]] population``, or a MOVES database's
``SourceTypeYear``) stands for that many vehicles: its TVV per vehicle per day [g] × population /
1000 is its inventory in kg/day (docs/conventions.md, "Inventories"). Three tables:

- ``totals``: per group and day, one column per method (kg/day);
- ``inventory``: the same per group, model year, fuel type, method and day (long);
- ``inventory_monthly``: per group, model year, fuel type and method, the run's mean day × the
  days of the run's month (kg/month).

Rows of a combined group (a MOVES fleet, the whole fleet ``(all)``) sum their members' rows, where
every member gives a population; they are not to be added to their members'.
"""

from __future__ import annotations

import calendar
from dataclasses import dataclass

import numpy as np
import pandas as pd

from fleetsim.analysis.comparison import METHOD_COLUMNS
from fleetsim.config import Scenario
from fleetsim.moves.fleet import FUEL_TYPES, VENTING_FUELS

#: comparison column -> totals column (per vehicle per day [g] -> the population's [kg/day]).
TOTAL_COLUMNS = {"per_vehicle_tvv_g": "per_vehicle_tvv_kg", "aggregate_tvv_g": "aggregate_tvv_kg",
                 "aggregate_fit_tvv_g": "aggregate_fit_tvv_kg",
                 "aggregate_published_tvv_g": "aggregate_published_tvv_kg"}
#: The days of a month when the run's month is not known (a mean month: 365.25 / 12).
MEAN_MONTH_DAYS = 365.25 / 12
#: Methods that follow MOVES under ``[aggregate] convention = "moves"``: MOVES computes a model
#: year's venting for gasoline (fuelTypeID 1) and scales it by gasoline's share (docs/model.md
#: §8), so their whole inventory is gasoline's.
MOVES_METHODS = ("aggregate", "aggregate-fit", "aggregate-published")
GASOLINE = 1


@dataclass(frozen=True)
class Inventories:
    """A run's inventory tables.

    ``totals`` (wide, kg/day), ``daily`` (``inventory``: kg/day by model year, fuel type and
    method) and ``monthly`` (``inventory_monthly``: kg/month).
    """

    totals: pd.DataFrame
    daily: pd.DataFrame
    monthly: pd.DataFrame


def month_days(month: int | None, year: int | None) -> float:
    """Return the days a month's inventory counts.

    The month's own (February's 29 in a leap calendar year; 28 when the year is not known), or
    :data:`MEAN_MONTH_DAYS` without a month.
    """
    if month is None:
        return MEAN_MONTH_DAYS
    return float(calendar.monthrange(year if year is not None else 2001, month)[1])


def inventories(comparison: pd.DataFrame, scenario: Scenario, combined: dict,
                fuel_splits: dict) -> Inventories | None:
    """Return the run's inventory tables, or None when no group gives a population.

    Parameters
    ----------
    comparison : pandas.DataFrame
        The run's comparison (daily TVV per vehicle of each method [g], per group and day).
    scenario : Scenario
    combined : dict
        Combined group -> {member: share} (:func:`fleetsim.analysis.report.combined_groups`).
    fuel_splits : dict
        Group -> :meth:`fleetsim.engine.summary.GroupTotals.fuel_split` (fuelTypeID -> (share
        of the group's vehicles, daily TVV per vehicle of the group they vent [g])); empty for a
        group whose every vehicle burns the scenario's fuel (all gasoline).
    """
    population = {g.name: g.population for g in scenario.groups if g.population is not None}
    if not population:
        return None
    groups = {g.name: g for g in scenario.groups}
    convention = scenario.aggregate.convention
    rows = []
    for name, pop in population.items():
        mine = comparison[comparison.group == name].sort_values("day")
        days = mine["day"].to_numpy()
        split = fuel_splits.get(name) or {GASOLINE: (1.0, mine["per_vehicle_tvv_g"].to_numpy())}
        g = groups[name]
        for method, stem in METHOD_COLUMNS.items():
            group_g = mine[f"{stem}_tvv_g"].to_numpy()
            if np.isnan(group_g).all():
                continue
            parts = fuel_fractions(method, convention, split)
            for fuel, (share, own_g) in split.items():
                # per-vehicle: what the fuel's vehicles vented, per vehicle of the group
                fuel_g = own_g if method == "per-vehicle" else group_g * parts[fuel]
                rows.append(pd.DataFrame({
                    "group": name, "model_year": g.moves.model_year if g.moves else -1,
                    "fuel_type": FUEL_TYPES[fuel], "method": method, "day": days,
                    "population": pop * share, "tvv_kg": fuel_g * pop / 1000.0}))
    daily = _with_combined(pd.concat(rows, ignore_index=True), combined, population,
                           ["fuel_type", "method", "day"], model_year=-1)
    daily["model_year"] = daily["model_year"].astype("int32")
    daily["day"] = daily["day"].astype("int32")
    return Inventories(_totals(comparison, population, combined), daily,
                       _monthly(daily, scenario))


def fuel_fractions(method: str, convention: str, split: dict | None) -> dict:
    """Return each fuel type's share of a method's vented mass in a group.

    fuelTypeID -> the share, per day (an array) for per-vehicle, else a number. ``split``:
    :meth:`fleetsim.engine.summary.GroupTotals.fuel_split` (empty or None: every vehicle burns
    the scenario's fuel, gasoline). per-vehicle: what each fuel type's own vehicles vented, of
    the day's whole; MOVES' methods under ``convention = "moves"``: gasoline's alone
    (:data:`MOVES_METHODS`); any other aggregate: the average vehicle stands for every vehicle
    that burns the fuel, shared by their population. Fuel types that do not vent: 0.
    """
    if not split:
        return {GASOLINE: 1.0}
    if method == "per-vehicle":
        total = sum(own for _, own in split.values())
        return {fuel: np.divide(own, total, out=np.zeros_like(total), where=total > 0)
                for fuel, (_, own) in split.items()}
    if convention == "moves" and method in MOVES_METHODS:
        return {fuel: float(fuel == GASOLINE) for fuel in split}
    venting = sum(share for fuel, (share, _) in split.items() if fuel in VENTING_FUELS)
    return {fuel: (share / venting if fuel in VENTING_FUELS and venting > 0 else 0.0)
            for fuel, (share, _) in split.items()}


def _monthly(daily: pd.DataFrame, scenario: Scenario) -> pd.DataFrame:
    """Return each (group, model year, fuel type, method)'s month.

    The mean of the run's days × the month's days [kg/month].
    """
    years = {g.moves.year for g in scenario.groups if g.moves is not None}
    year = years.pop() if len(years) == 1 else None
    month = scenario.environment.month
    days = month_days(month, year)
    keys = ["group", "model_year", "fuel_type", "method"]
    out = daily.groupby(keys, sort=False)[["population", "tvv_kg"]].mean().reset_index()
    out["tvv_kg"] = out["tvv_kg"] * days
    out.insert(4, "month", np.int32(month if month is not None else -1))
    out.insert(5, "days", days)
    return out


def _totals(comparison: pd.DataFrame, population: dict, combined: dict) -> pd.DataFrame:
    """``totals``: per group and day, each method's kg/day (the inventory, wide)."""
    mine = comparison[comparison.group.isin(population)]
    out = mine[["group", "day"]].copy()
    out["population"] = mine.group.map(population).astype(float)
    for src, dst in TOTAL_COLUMNS.items():
        out[dst] = mine[src] * out["population"] / 1000.0
    return _with_combined(out, combined, population, ["day"])


def _with_combined(rows: pd.DataFrame, combined: dict, population: dict, keys: list[str],
                   **constant) -> pd.DataFrame:
    """Return the groups' ``rows`` and each combined group's beside them.

    A combined group's rows are its members' summed by ``keys``, where every member gives a
    population; ``constant``: columns a combined row takes as given (not summed).
    """
    parts = [rows]
    for name, share in combined.items():
        if all(m in population for m in share):
            members = rows[rows.group.isin(share)].drop(columns=["group", *constant])
            summed = members.groupby(keys, sort=False).sum(min_count=1).reset_index()
            parts.append(summed.assign(group=name, **constant))
    return pd.concat(parts, ignore_index=True)[list(rows.columns)]
