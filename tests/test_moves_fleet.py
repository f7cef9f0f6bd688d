"""MOVES fleets, weather and export (issue 11): default fleets by calendar year, zone
temperatures, leaks per vehicle, and a cumTVVCoeffs file MOVES can load."""

from __future__ import annotations

import math
import textwrap
import warnings

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.cli import main
from fleetsim.errors import FleetsimInputError
from fleetsim.fleet import plan_fleet
from fleetsim.io.moves_export import MOVES_COLUMNS, evaluate_expression, read_moves_csv
from fleetsim.moves.fleet import LEAK_SHARES, age_group_of, model_year_group_contains
from fleetsim.scenario import parse_scenario

from .conftest import MOVES_DIR


def fleet_text(n=3000, source_type=21, year=2020, days=2, extra="", env=None, group_extra=""):
    env = env or 'diurnal = { min_f = 72.0, max_f = 96.0, shape = "sine" }'
    return textwrap.dedent(f"""
        [scenario]
        name = "mf"
        seed = 11
        days = {days}
        [environment]
        {env}
        [fuel]
        rvp_psi = 9.0
        ethanol_pct = 10.0
        [[groups]]
        name = "fleet"
        moves_fleet = {{ source_type = {source_type}, year = {year} }}
        vehicles = {n}
        {group_extra}
        """) + extra


def shared(name):
    return pd.read_csv(MOVES_DIR / name)


def test_model_year_shares_follow_the_age_distribution():
    n = 200_000
    s = parse_scenario(fleet_text(n=n))
    dist = shared("sourcetypeagedistribution.csv")
    p = dist[(dist.sourceTypeID == 21) & (dist.yearID == 2020)].set_index("ageID").ageFraction
    drawn = {g.moves.age: g.vehicles for g in s.groups}
    assert sum(drawn.values()) == n
    for age, share in p.items():
        sigma = math.sqrt(share * (1 - share) / n)
        assert abs(drawn.get(age, 0) / n - share) < 4 * sigma + 1e-12, age
    assert {g.name for g in s.groups} == {f"fleet/MY{2020 - a}" for a in drawn}


@pytest.mark.parametrize("source_type, reg", [(21, 20), (31, 30), (32, 30)])
def test_moves_parameters_per_model_year_are_exact(source_type, reg):
    s = parse_scenario(fleet_text(n=20_000, source_type=source_type))
    table = shared("cumtvvcoeffs.csv")
    curves = {"T0": "moves-t0", "T1": "moves-t1", "T2": "moves-t2", "T3": "moves-1996",
              "T4": "moves-1997", "T5": "moves-1998"}
    for g in s.groups:
        my, age = g.moves.model_year, g.moves.age
        rows = table[(table.regClassID == reg) & (table.ageGroupID == age_group_of(age))]
        row = rows[[model_year_group_contains(int(x), my) for x in rows.modelYearGroupID]].iloc[0]
        a = dict(g.attributes)
        assert a["canister_g"] == row.averageCanisterCapacity
        assert a["tank_gal"] == row.tankSize
        assert a["fill_fraction"] == row.tankFillFraction
        assert a["backpurge_fraction"] == row.backPurgeFactor
        assert g.published_curve == curves[row.tvvEquation]
        assert g.published_capacity_g == row.averageCanisterCapacity
        assert g.moves.leak_fraction == row.leakFraction
        assert g.moves.leak_share == LEAK_SHARES[row.leakEquation]


def test_group_attributes_override_moves():
    s = parse_scenario(fleet_text(group_extra="fill_fraction = 0.6\ncanister_g = { dist = "
                                  '"normal", mean = 150.0, sd = 20.0, min = 50.0 }'))
    for g in s.groups:
        a = dict(g.attributes)
        assert a["fill_fraction"] == 0.6 and a["canister_g"].dist == "normal"


def test_leak_shares_per_age_group_within_sampling_error():
    s = parse_scenario(fleet_text(n=300_000, year=2030))
    plan = plan_fleet(s)
    by_group: dict[int, list] = {}
    for gi, g in enumerate(s.groups):
        chunk = plan.build(gi, 0, g.vehicles)
        # Only a vehicle that burns the fuel leaks (diesel and electric ones vent nothing).
        assert not (chunk.leaks[~chunk.vents] > 0).any()
        by_group.setdefault(g.moves.age_group, []).append(
            (int(chunk.vents.sum()), int((chunk.leaks > 0).sum()), g.moves.leak_fraction))
    for age_group, parts in by_group.items():
        n = sum(p[0] for p in parts)
        expected = sum(p[0] * p[2] for p in parts) / n
        got = sum(p[1] for p in parts) / n
        sigma = math.sqrt(max(expected * (1 - expected), 1e-12) / n)
        assert abs(got - expected) < 4 * sigma + 1e-9, (age_group, got, expected)


@pytest.fixture(scope="module")
def fleet_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("mf") / "mf.toml"
    path.write_text(fleet_text(n=3000, env='moves_zone = { state = "AZ", month = 7 }'))
    return fleetsim.run(fleetsim.load_scenario(path), path.parent / "out", figures=True)


def test_a_leaker_vents_at_least_k_of_its_tvg(fleet_run):
    v = fleet_run.vehicles
    d = fleet_run.vehicle_daily.merge(v[["group", "vehicle_id", "leaking"]], on=["group",
                                                                                 "vehicle_id"])
    k = {g.name: g.moves.leak_share for g in fleet_run.scenario.groups}
    leakers = d[d.leaking]
    assert len(leakers) > 0
    assert (leakers.tvv_g >= leakers.group.map(k) * leakers.tvg_g * (1 - 1e-12)).all()
    assert set(v.columns) >= {"model_year", "age", "leaking", "tvv_equation"}
    assert set(v.tvv_equation) <= {"T0", "T1", "T2", "T3", "T4", "T5"}


def test_mass_balance_with_leaks(fleet_run):
    d = fleet_run.vehicle_daily
    by = d.groupby(["group", "vehicle_id"])
    last = d.loc[by["day"].idxmax()].set_index(["group", "vehicle_id"])
    rhs = by.tvv_g.sum() + by.backpurge_g.sum() + by.drive_purge_g.sum() + last.load_end_g
    np.testing.assert_allclose(by.tvg_g.sum(), rhs, rtol=1e-10)


def test_leaks_agree_between_engines(tmp_path):
    s = parse_scenario(fleet_text(n=400, days=1))
    a = fleetsim.run(s, tmp_path / "a", engine="agents", figures=False).vehicle_daily
    v = fleetsim.run(s, tmp_path / "v", figures=False).vehicle_daily
    pd.testing.assert_frame_equal(a, v)


def test_the_fleet_roll_up_weights_model_years_by_their_shares(fleet_run):
    c = fleet_run.comparison
    parts = [g for g in fleet_run.scenario.groups if g.parent == "fleet"]
    total = sum(g.weight for g in parts)
    for day in (1, 2):
        rows = c[c.day == day].set_index("group")
        expected = sum(g.weight / total * rows.loc[g.name, "per_vehicle_tvv_g"] for g in parts)
        assert rows.loc["fleet", "per_vehicle_tvv_g"] == pytest.approx(expected, rel=1e-12)
    assert (fleet_run.path / "figures" / "model_years.png").stat().st_size > 10_000


@pytest.mark.parametrize("zone, month, env", [
    (40000, 7, 'moves_zone = { state = "AZ", month = 7 }'),
    (40000, 1, "moves_zone = { state = 4, month = 1 }"),
    (170310, 8, 'moves_zone = { county = "17031", month = 8 }'),
])
def test_weather_profiles_are_the_tables(zone, month, env):
    s = parse_scenario(fleet_text(n=10, env=env))
    z = shared("zonemonthhour.csv")
    rows = z[(z.zoneID == zone) & (z.monthID == month)].sort_values("hourID")
    # On MOVES' clock (MODEL.md §8) instant 0 takes hourID 24 and instant k hourID k.
    t, rh = list(rows.temperature), list(rows.relHumidity)
    assert s.environment.ambient_f == tuple([t[23], *t[:23]])
    assert s.environment.relative_humidity_pct == tuple([rh[23], *rh[:23]])


def test_export_has_moves_schema_keys_and_expressions(fleet_run):
    path = fleet_run.path / "cumtvvcoeffs_moves.csv"
    table = pd.read_csv(path)
    assert tuple(table.columns) == MOVES_COLUMNS
    assert tuple(pd.read_csv(MOVES_DIR / "cumtvvcoeffs.csv").columns) == MOVES_COLUMNS
    keys = {(g.moves.reg_class, g.moves.model_year_group, g.moves.age_group)
            for g in fleet_run.scenario.groups}
    assert set(zip(table.regClassID, table.modelYearGroupID, table.ageGroupID)) == keys
    assert (table.polProcessID == 112).all()
    assert not table.tvvEquation.str.contains(r"\^").any()
    back = read_moves_csv(path)
    for expr, curve, leak in zip(back.tvvEquation, back.curve, back.leakEquation):
        for x in (0.0, 50.0, 137.5, 300.0):
            assert evaluate_expression(expr, x, "Xn") == pytest.approx(curve(x), abs=1e-9)
        assert evaluate_expression(leak, 10.0, "TVGdaily") in {10 * k for k in LEAK_SHARES.values()}
    for col in ("backPurgeFactor", "averageCanisterCapacity", "leakFraction", "tankSize"):
        assert pd.api.types.is_float_dtype(table[col])


@pytest.mark.parametrize("text, key", [
    (fleet_text(source_type=99), "groups[0].moves_fleet.source_type"),
    (fleet_text(year=1875), "groups[0].moves_fleet.year"),
    (fleet_text(env='moves_zone = { state = "AZ", month = 13 }'), "environment.moves_zone.month"),
    (fleet_text(env='moves_zone = { county = "99999", month = 8 }'),
     "environment.moves_zone.county"),
    (fleet_text(env='moves_zone = { state = "AZ", month = 7 }\nambient_f = ' + str([70.0] * 24)),
     "environment."),
    (fleet_text(group_extra='table = "v.csv"'), "groups[0].moves_fleet"),
])
def test_bad_moves_input_is_one_keyed_line(tmp_path, capsys, text, key):
    (tmp_path / "v.csv").write_text("vehicle_id,canister_g,headspace_gal\n1,100,10\n")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"fleetsim: error: {key}"), err


def test_the_calendar_years_scenarios_readme_lists_are_the_ones_that_run(tmp_path, capsys):
    """scenarios/README.md says which calendar years a moves_fleet takes: each of them is
    accepted for every light-duty source type, and the years around them are refused in one
    line naming the key. The years are MOVES' sourceTypeAgeDistribution's, read apart from the
    README: the two lists must agree."""
    import re

    from fleetsim.cli import main

    from .conftest import ROOT

    text = " ".join((ROOT / "scenarios" / "README.md").read_text(encoding="utf-8").split())
    single, first, last = map(int, re.search(r"calendar years (\d{4}) and (\d{4})–(\d{4})",
                                             text).groups())
    listed = [single, *range(first, last + 1)]
    dist = shared("sourcetypeagedistribution.csv")
    for source_type in (21, 31, 32):
        assert sorted(dist[dist.sourceTypeID == source_type].yearID.unique()) == listed
    for year, status in ((single, 0), (first, 0), (2005, 0), (last, 0), (single + 1, 2),
                         (first - 1, 2), (last + 1, 2)):
        for source_type in (21, 31, 32):
            path = tmp_path / "y.toml"
            path.write_text(f'[scenario]\nname = "y"\n[environment]\nmoves_zone = {{ state = '
                            f'"AZ", month = 7 }}\n[fuel]\nrvp_psi = 9\nethanol_pct = 10\n'
                            f'[[groups]]\nname = "c"\nmoves_fleet = {{ source_type = '
                            f'{source_type}, year = {year} }}\nvehicles = 50\n')
            assert main(["validate", str(path)]) == status, (year, source_type)
            err = capsys.readouterr().err
            if status:
                assert err.startswith("fleetsim: error: groups[0].moves_fleet.year: ") and \
                    err.count("\n") == 1, err


def _no_canister_model_years():
    """The model years cumTVVCoeffs gives no canister (averageCanisterCapacity 0), read from
    MOVES' table apart from fleetsim's lookup."""
    c = shared("cumtvvcoeffs.csv")
    rows = c[(c.polProcessID == 112) & c.regClassID.isin([20, 30])
             & (c.averageCanisterCapacity == 0)]
    years = set()
    for group_id in rows.modelYearGroupID.unique():
        lo, hi = (group_id, group_id) if group_id < 10000 else divmod(group_id, 10000)
        years |= set(range(lo, hi + 1))
    return years


@pytest.mark.parametrize("source_type", [21, 31, 32])
def test_a_1990_fleet_runs_and_its_vehicles_without_a_canister_vent_all_their_tvg(
        tmp_path, source_type):
    """MOVES' model years 1950–1970 have no canister (cumTVVCoeffs averageCanisterCapacity 0,
    leakFraction 1): in a 1990 fleet every such vehicle's TVV is its TVG, hour after hour,
    whatever its leak (MODEL.md §8's end)."""
    bare = _no_canister_model_years()
    assert bare == set(range(1950, 1971))
    text = fleet_text(n=1500, source_type=source_type, year=1990, days=2,
                      env='moves_zone = { state = "AZ", month = 7 }',
                      extra='[aggregate]\nconvention = "moves"\n')
    result = fleetsim.run(parse_scenario(text), tmp_path / "out", figures=False)
    v = result.vehicles
    assert (v.model_year.isin(bare) == (v.canister_g == 0)).all()
    d = result.vehicle_daily.merge(v[["group", "vehicle_id", "model_year", "fuel_type"]],
                                   on=["group", "vehicle_id"])
    bare_rows = d[d.model_year.isin(bare) & (d.fuel_type == "gasoline")]
    assert len(bare_rows) > 20 and (bare_rows.tvg_g > 1).all()
    np.testing.assert_allclose(bare_rows.tvv_g, bare_rows.tvg_g, rtol=1e-12, atol=0)
    assert (bare_rows.load_end_g == 0).all() and (bare_rows.backpurge_g == 0).all()
    # The vehicles with a canister hold some vapor: the bare ones are not the rule for all.
    kept = d[~d.model_year.isin(bare) & (d.fuel_type == "gasoline")]
    assert (kept.tvv_g < kept.tvg_g).mean() > 0.5
    assert np.isfinite(result.comparison.select_dtypes("number").fillna(0)).all().all()


def test_a_vehicle_without_a_canister_vents_its_tvg_in_either_engine(tmp_path):
    """canister_g = 0 is a vehicle without a canister: per hour TVV = TVG (the rule's
    breakthrough past a capacity of 0), in the vectorized stepper and the SimPy agents, with
    drives between parks; nothing is ever loaded or purged."""
    text = textwrap.dedent("""
        [scenario]
        name = "bare"
        seed = 3
        days = 3
        [environment]
        diurnal = { min_f = 65.0, max_f = 105.0, shape = "sine" }
        [fuel]
        rvp_psi = 9.0
        [activity]
        source = "moves-sample"
        [[groups]]
        name = "bare"
        vehicles = 60
        tank_gal = 15.0
        fill_fraction = 0.4
        canister_g = 0
        capacity_fraction = 0.9
        """)
    s = parse_scenario(text)
    for engine in ("vectorized", "agents"):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no division by K̄ = 0 anywhere, figures included
            r = fleetsim.run(s, tmp_path / engine, engine=engine,
                             figures=engine == "vectorized", hourly_vehicles=True)
        d = r.vehicle_daily
        assert (d.tvg_g > 1).all(), engine
        np.testing.assert_allclose(d.tvv_g, d.tvg_g, rtol=1e-12, atol=0)
        assert (d.load_end_g == 0).all() and (d.drive_purge_g == 0).all(), engine
        h = pd.read_parquet(r.path / "vehicle_hourly.parquet")
        np.testing.assert_allclose(h.tvv_g, h.tvg_g, rtol=1e-12, atol=1e-15)
        # Every method's fleet curve of a fleet without canisters is TVV = TVG.
        c = r.comparison[r.comparison.group == "bare"]
        np.testing.assert_allclose(c.aggregate_tvv_g, c.per_vehicle_tvv_g, rtol=1e-9)
    assert (tmp_path / "vectorized" / "figures" / "normalized_curves.png").stat().st_size > 5000


def test_im_coverage_mixes_leak_fractions_as_moves_does(tmp_path):
    """Issue 32 item 8: ``moves_fleet.im_coverage`` c is MOVES' IMAdjustFract: a vehicle leaks
    with (1 − c)·leakFraction + c·leakFractionIM, and MOVES' own average vehicle mixes its
    stmy leak fractions the same way (TVV-9's emissionQuant blend; TVV-5 is linear in lf)."""
    c = 0.8
    s = parse_scenario(fleet_text(n=40_000, group_extra="").replace(
        "year = 2020 }", f"year = 2020, im_coverage = {c} }}"))
    coeffs = shared("cumtvvcoeffs.csv")
    for g in s.groups:
        row = coeffs[(coeffs.regClassID == 20)
                     & (coeffs.modelYearGroupID == g.moves.model_year_group)
                     & (coeffs.ageGroupID == g.moves.age_group)].iloc[0]
        expected = (1 - c) * row.leakFraction + c * row.leakFractionIM
        assert g.moves.vehicle_leak_fraction == pytest.approx(expected, rel=1e-12)
        rows = [dict(r) for _, r in g.moves.gasoline_rows]
        fractions = [f for f, _ in g.moves.gasoline_rows]
        moves = sum(f * ((1 - c) * r["leakFraction"] + c * r["leakFractionIM"])
                    for f, r in zip(fractions, rows))
        assert g.moves.moves_leak_fraction() == pytest.approx(moves, rel=1e-12)
    # the draws follow the mixed fraction: MY2005 (age 15) has enough vehicles to see it
    result = fleetsim.run(s, tmp_path / "im", figures=False)
    v = result.vehicles
    drawn = v.groupby("group").leaking.mean()
    for g in s.groups:
        n = g.vehicles
        p = g.moves.vehicle_leak_fraction
        if n >= 1000 and 0 < p < 1:
            assert abs(drawn[g.name] - p) < 5 * (p * (1 - p) / n) ** 0.5 + 1e-9, g.name


def test_im_coverage_outside_0_1_is_one_keyed_line():
    with pytest.raises(FleetsimInputError, match=r"groups\[0\]\.moves_fleet\.im_coverage: "):
        parse_scenario(fleet_text().replace("year = 2020 }", "year = 2020, im_coverage = 1.5 }"))
