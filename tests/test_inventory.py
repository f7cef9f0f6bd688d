"""Inventories (issue 33 item 3): kg per day and per month by model year, fuel type and method,
wherever a population is known (docs/conventions.md, Inventories). Each number is checked
against an independent sum over the run's own vehicle tables, or the comparison it scales."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.analysis.inventory import MEAN_MONTH_DAYS, month_days
from fleetsim.cli import main
from fleetsim.scenario import parse_scenario

from .test_moves_fleet import fleet_text

POPULATION = 1_000_000


@pytest.fixture(scope="module")
def moves_run(tmp_path_factory):
    """A MOVES car fleet in Arizona's July zone, MOVES' convention, with a population."""
    out = tmp_path_factory.mktemp("inv") / "run"
    text = fleet_text(n=3000, days=3, env='moves_zone = { state = "AZ", month = 7 }',
                      extra='[aggregate]\nconvention = "moves"\n',
                      group_extra=f"population = {POPULATION}")
    return fleetsim.run(parse_scenario(text), out, figures=False)


def _members(run) -> list[str]:
    return [g for g in run.comparison.group.unique() if "/MY" in g]


def test_per_vehicle_inventory_by_fuel_type_is_what_those_vehicles_vented(moves_run):
    """Σ over a fuel type's vehicles of weight × daily TVV, over the group's weight, × the
    group's population / 1000: from vehicles and vehicle_daily, not from the run's sums."""
    inv = moves_run.inventory
    vehicles = moves_run.vehicles[["group", "vehicle_id", "weight", "fuel_type"]]
    daily = moves_run.vehicle_daily.merge(vehicles, on=["group", "vehicle_id"])
    pops = moves_run.scenario.groups
    pop = {g.name: g.population for g in pops}
    group_w = vehicles.groupby("group").weight.sum()
    checked = set()
    for (group, fuel, day), rows in daily.groupby(["group", "fuel_type", "day"]):
        want = (rows.weight * rows.tvv_g).sum() / group_w[group] * pop[group] / 1000.0
        got = inv[(inv.group == group) & (inv.fuel_type == fuel) & (inv.day == day)
                  & (inv.method == "per-vehicle")]
        assert len(got) == 1, (group, fuel, day)
        assert got.tvv_kg.iloc[0] == pytest.approx(want, rel=1e-9, abs=1e-12)
        share = vehicles[(vehicles.group == group) & (vehicles.fuel_type == fuel)].weight.sum()
        assert got.population.iloc[0] == pytest.approx(pop[group] * share / group_w[group],
                                                       rel=1e-12)
        checked.add(fuel)
    assert {"gasoline", "e85"} <= checked  # the fleet has both (3000 cars: some of each)
    no_vent = inv[inv.fuel_type.isin(["diesel", "electric"])]
    assert len(no_vent) and (no_vent.tvv_kg == 0).all()


def test_each_fuel_type_adds_up_to_the_groups_totals(moves_run):
    inv, totals = moves_run.inventory, moves_run.totals
    for group in _members(moves_run) + ["fleet"]:
        mine = inv[(inv.group == group) & (inv.method == "per-vehicle")].groupby("day").tvv_kg.sum()
        theirs = totals[totals.group == group].set_index("day").per_vehicle_tvv_kg
        np.testing.assert_allclose(mine.sort_index(), theirs.sort_index(), rtol=1e-9)
        pops = inv[(inv.group == group) & (inv.method == "per-vehicle") & (inv.day == 1)]
        assert pops.population.sum() == pytest.approx(totals[(totals.group == group)
                                                             & (totals.day == 1)]
                                                      .population.iloc[0], rel=1e-12)


def test_moves_methods_are_gasolines_and_fleetsims_average_vehicle_is_shared(moves_run):
    """Under convention = "moves", MOVES' methods are fuelTypeID 1's alone; the -fleetsim twins'
    average vehicle stands for gasoline and E85 by their populations."""
    inv, comp = moves_run.inventory, moves_run.comparison
    for group in _members(moves_run):
        g = next(x for x in moves_run.scenario.groups if x.name == group)
        c = comp[comp.group == group].set_index("day")
        mine = inv[inv.group == group]
        moves = mine[mine.method == "aggregate"].set_index(["fuel_type", "day"]).tvv_kg
        gas = moves.xs("gasoline")
        np.testing.assert_allclose(gas, c.aggregate_tvv_g * g.population / 1000.0, rtol=1e-12)
        assert (moves.drop("gasoline", level="fuel_type") == 0).all()
        twin = mine[mine.method == "aggregate-fleetsim"]
        pop = twin[twin.day == 1].set_index("fuel_type").population
        venting = pop.get("gasoline", 0.0) + pop.get("e85", 0.0)
        for fuel in ("gasoline", "e85"):
            if fuel not in pop:
                continue
            got = twin[twin.fuel_type == fuel].set_index("day").tvv_kg
            want = c.aggregate_fleetsim_tvv_g * g.population / 1000.0 * pop[fuel] / venting
            np.testing.assert_allclose(got, want, rtol=1e-12)


def test_combined_rows_sum_their_members(moves_run):
    inv = moves_run.inventory
    keys = ["fuel_type", "method", "day"]
    members = inv[inv.group.isin(_members(moves_run))].groupby(keys).tvv_kg.sum()
    fleet = inv[inv.group == "fleet"].set_index(keys).tvv_kg
    assert (inv[inv.group == "fleet"].model_year == -1).all()
    np.testing.assert_allclose(fleet.reindex(members.index), members, rtol=1e-12, atol=1e-12)


def test_a_month_is_the_runs_mean_day_times_julys_31_days(moves_run):
    inv, monthly = moves_run.inventory, moves_run.inventory_monthly
    assert (monthly.month == 7).all() and (monthly.days == 31.0).all()
    keys = ["group", "model_year", "fuel_type", "method"]
    want = inv.groupby(keys).tvv_kg.sum() / 3 * 31  # three days in the run
    got = monthly.set_index(keys).tvv_kg
    np.testing.assert_allclose(got.reindex(want.index), want, rtol=1e-12)


def test_the_summary_prints_the_fleets_month(moves_run, capsys):
    assert main(["show", str(moves_run.path)]) == 0
    out = capsys.readouterr().out
    assert "Inventory per month [kg/month] (July, 31 days" in out
    m = moves_run.inventory_monthly
    per_vehicle = m[(m.group == "fleet") & (m.method == "per-vehicle")].tvv_kg.sum()
    line = next(x for x in out.splitlines() if x.startswith("fleet ") and "," in x
                and f"{per_vehicle:,.2f}" in x)
    assert line


def test_month_days():
    """The days a month counts: calendar days, February by the year, a mean month without one."""
    assert month_days(7, 2020) == 31 and month_days(4, None) == 30
    assert month_days(2, 2020) == 29 and month_days(2, 2021) == 28 and month_days(2, None) == 28
    assert month_days(None, 2020) == MEAN_MONTH_DAYS == pytest.approx(30.4375)


def test_a_plain_group_is_gasoline_and_a_run_without_a_month_counts_a_mean_month(tmp_path):
    text = fleet_text(n=10, days=2).split("[[groups]]")[0] + """
[[groups]]
name = "cars"
vehicles = 50
population = 20000
headspace_gal = 10.0
canister_g = 80.0
"""
    r = fleetsim.run(parse_scenario(text), tmp_path / "o", figures=False)
    inv, monthly, comp = r.inventory, r.inventory_monthly, r.comparison
    assert set(inv.fuel_type) == {"gasoline"} and (inv.model_year == -1).all()
    pv = inv[inv.method == "per-vehicle"].set_index("day").tvv_kg
    np.testing.assert_allclose(pv, comp.set_index("day").per_vehicle_tvv_g * 20000 / 1000.0,
                               rtol=1e-12)
    assert (monthly.month == -1).all() and (monthly.days == 365.25 / 12).all()
    assert monthly[monthly.method == "per-vehicle"].tvv_kg.iloc[0] == pytest.approx(
        pv.mean() * 365.25 / 12, rel=1e-12)


def test_no_population_no_inventory(tmp_path):
    text = fleet_text(n=300, days=1)
    r = fleetsim.run(parse_scenario(text), tmp_path / "o", figures=False)
    assert r.inventory is None and r.inventory_monthly is None and r.totals is None
    assert not (tmp_path / "o" / "inventory.parquet").exists()
    assert isinstance(r.comparison, pd.DataFrame)
