"""Every vehicle its own fuel type, and MOVES' own average vehicle (MODEL.md §8; issue 20).

The expected numbers are computed here from the bundled MOVES tables (cumtvvcoeffs.csv,
sourcetypeagedistribution.csv, samplevehiclepopulation.csv), written out as MOVES' SQL does
(MultidayTankVaporVentingCalculator.sql: stmyTVVCoeffs = Σ regClassFraction × cumTVVCoeffs
column, the fractions of one fuel type), not read back from fleetsim's own code.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.aggregate import AverageVehicle, vented
from fleetsim.aggregate.moves import moves_states
from fleetsim.engine.timeline import build_timeline
from fleetsim.fleet import plan_fleet
from fleetsim.physics import published as sets
from fleetsim.scenario import parse_scenario

from .conftest import MOVES_DIR
from .test_moves_fleet import fleet_text

FUEL_NAMES = {1: "gasoline", 2: "diesel", 5: "e85", 9: "electric"}
AGE_GROUPS = ((3, 0, 3), (405, 4, 5), (607, 6, 7), (809, 8, 9), (1014, 10, 14), (1519, 15, 19),
              (2099, 20, 200))  # shared/moves/README.md, "Keys"


def table(name):
    return pd.read_csv(MOVES_DIR / name)


def fuel_shares(source_type, model_year):
    p = table("samplevehiclepopulation.csv")
    rows = p[(p.sourceTypeID == source_type) & (p.modelYearID == model_year)]
    return rows.groupby("fuelTypeID").stmyFraction.sum().to_dict()


def coeffs_row(reg, model_year, age):
    age_group = next(g for g, lo, hi in AGE_GROUPS if lo <= age <= hi)
    c = table("cumtvvcoeffs.csv")
    c = c[(c.regClassID == reg) & (c.ageGroupID == age_group) & (c.polProcessID == 112)]

    def holds(g):
        return g == model_year if g < 10000 else g // 10000 <= model_year <= g % 10000

    rows = c[[holds(int(g)) for g in c.modelYearGroupID]]
    assert len(rows) == 1
    return rows.iloc[0]


def moves_average(source_type, year, model_year):
    """MOVES' stmyTVVCoeffs of gasoline (fuel type 1) for one source type and model year."""
    p = table("samplevehiclepopulation.csv")
    rows = p[(p.sourceTypeID == source_type) & (p.modelYearID == model_year)
             & (p.fuelTypeID == 1)]
    fractions = rows.groupby("regClassID").stmyFraction.sum()
    out = dict.fromkeys(("averageCanisterCapacity", "tankSize", "tankFillFraction",
                         "backPurgeFactor", "leakFraction"), 0.0)
    for reg, f in fractions.items():
        row = coeffs_row(int(reg), model_year, year - model_year)
        for col in out:
            out[col] += f * float(row[col])
    out["share"] = float(fractions.sum())
    return out


def test_fuel_type_shares_follow_sample_vehicle_population():
    s = parse_scenario(fleet_text(n=400_000, year=2020))
    plan = plan_fleet(s)
    checked = 0
    for gi, g in enumerate(s.groups):
        chunk = plan.build(gi, 0, g.vehicles)
        expected = fuel_shares(21, g.moves.model_year)
        n = g.vehicles
        for fuel, share in expected.items():
            got = float(np.mean(chunk.fuel_type_id == fuel))
            sigma = math.sqrt(max(share * (1 - share), 1e-12) / n)
            assert abs(got - share) < 4.5 * sigma + 1e-9, (g.name, fuel, got, share)
            checked += share > 0
    assert checked > 60  # gasoline in every model year and diesel, E85, electric in many


def test_fuel_type_shares_quoted_in_the_issue():
    # 2020's passenger cars of model year 2020: 94.1 % gasoline, 4.1 % electric, 1.8 % E85;
    # model year 1982: 10.7 % diesel (issue 20).
    my2020, my1982 = fuel_shares(21, 2020), fuel_shares(21, 1982)
    assert (round(my2020[1], 3), round(my2020[9], 3), round(my2020[5], 3)) == (0.941, 0.041,
                                                                               0.018)
    assert round(my1982[2], 3) == 0.107


@pytest.fixture(scope="module")
def moves_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fuel")
    text = fleet_text(n=20000, year=2020, days=2,
                      env='moves_zone = { state = "AZ", month = 7 }',
                      extra='[aggregate]\nconvention = "moves"\n[analysis]\nbootstrap = 0\n')
    path = out / "s.toml"
    path.write_text(text)
    return fleetsim.run(fleetsim.load_scenario(path), out / "o", figures=False)


def test_diesel_and_electric_vehicles_vent_nothing(moves_run):
    v, d = moves_run.vehicles, moves_run.vehicle_daily
    assert set(v.fuel_type.astype(str)) <= set(FUEL_NAMES.values())
    assert {"gasoline", "diesel", "electric", "e85"} <= set(v.fuel_type.astype(str))
    per = d.groupby(["group", "vehicle_id"], observed=True)[["tvg_g", "tvv_g"]].sum()
    per = per.join(v.set_index(["group", "vehicle_id"])[["fuel_type", "leaking"]])
    still = per.fuel_type.astype(str).isin(["diesel", "electric"])
    assert still.sum() > 50
    assert (per.loc[still, ["tvg_g", "tvv_g"]] == 0).all().all()
    assert not per.loc[still, "leaking"].any()
    assert (per.loc[~still, "tvg_g"] > 0).all()
    # The per-vehicle method's mean counts them as 0 g: the day's TVG per vehicle is the
    # weighted mean over every vehicle, venting or not.
    fh = moves_run.fleet_hourly
    g = "fleet/MY2020"
    mine = per.loc[g]
    w = v.set_index(["group", "vehicle_id"]).loc[g, "weight"]
    expected = float((mine.tvg_g * w).sum() / w.sum())
    got = fh[(fh.method == "per-vehicle") & (fh.group == g)].tvg_g.sum()
    assert got == pytest.approx(expected, rel=1e-9)


def test_moves_average_vehicle_is_stmy_tvv_coeffs(moves_run):
    av = moves_run.average_vehicles
    mine = av[av.convention == "moves"].set_index("model_year")
    assert len(mine) == av.group.str.startswith("fleet/MY").sum() / 2
    for my, row in mine.iterrows():
        m = moves_average(21, 2020, int(my))
        assert row.canister_g == pytest.approx(m["averageCanisterCapacity"], rel=1e-12)
        assert row.tank_gal == pytest.approx(m["tankSize"], rel=1e-12)
        assert row.fill_fraction == pytest.approx(m["tankFillFraction"], rel=1e-12)
        assert row.backpurge_fraction == pytest.approx(m["backPurgeFactor"], rel=1e-12)
        assert row.leak_fraction == pytest.approx(m["leakFraction"], rel=1e-12, abs=1e-15)
        assert row.gasoline_share == pytest.approx(m["share"], rel=1e-12)
        assert row.headspace_gal == pytest.approx(
            m["tankSize"] * (1 - m["tankFillFraction"]), rel=1e-12)
    # MOVES' quirk quoted in shared/moves/README.md: MY1982 cars get 0.8933 × 72.8 = 65.03 g.
    assert mine.loc[1982, "canister_g"] == pytest.approx(65.03, abs=0.005)
    own = av[av.convention == "fleetsim"].set_index("model_year")
    assert own.loc[1982, "canister_g"] == pytest.approx(72.8, rel=1e-12)


def test_fleetsim_average_vehicle_is_unscaled_over_venting_vehicles(moves_run):
    av = moves_run.average_vehicles
    own = av[av.convention == "fleetsim"].set_index("group")
    v = moves_run.vehicles
    for group, row in own.iterrows():
        mine = v[v.group == group]
        vents = mine.fuel_type.astype(str).isin(["gasoline", "e85"])
        share = float(mine.weight[vents].sum() / mine.weight.sum())
        assert row.gasoline_share == pytest.approx(share, rel=1e-12)
        r = coeffs_row(20, int(row.model_year), 2020 - int(row.model_year))
        assert row.canister_g == pytest.approx(float(r.averageCanisterCapacity), rel=1e-12)
        assert row.tank_gal == pytest.approx(float(r.tankSize), rel=1e-12)


def test_moves_method_weights_its_scaled_vehicle_by_the_share_again(moves_run):
    """aggregate-published of MY1982 under MOVES' convention, by hand: the stmy vehicle's X
    path on MOVES' T curve, the leak blend on the peak hour before its tail, × s."""
    g = "fleet/MY1982"
    m = moves_average(21, 2020, 1982)
    s = moves_run.scenario
    row = coeffs_row(20, 1982, 38)
    assert row.tvvEquation == "T0"
    vehicle = AverageVehicle(m["tankSize"] * (1 - m["tankFillFraction"]),
                             m["averageCanisterCapacity"], m["backPurgeFactor"], 9.0, 10.0)
    tl = build_timeline(s)
    states = moves_states(vehicle, tl, pressure_inhg=s.environment.pressure_inhg)
    tvv = vented(states, sets.MOVES_T0)  # no leak: the blend is written out below
    lf, k = m["leakFraction"], 0.351  # leak label L9 (shared/moves/README.md)
    assert row.leakEquation == "L9" and lf > 0
    blended = (1 - lf) * tvv + lf * k * states["tvg_g"]
    tail = states["tail_of"] >= 0
    blended[tail] = blended[states["tail_of"][tail]] * states["tail_factor"][tail]
    fh = moves_run.fleet_hourly
    got = fh[(fh.method == "aggregate-published") & (fh.group == g)].tvv_g.to_numpy()
    np.testing.assert_allclose(got, m["share"] * blended, rtol=1e-12, atol=1e-15)
    assert got.sum() > 1.0


def test_leakers_canister_part_is_what_they_vent_beyond_k_tvg(moves_run):
    """comparison.leak_canister_tvv_g, by hand from the vehicle tables: Σ w·(TVV − k·TVG) over
    the leaking vehicles / Σ w, per group and day (k of each model year's leak label)."""
    v = moves_run.vehicles.set_index(["group", "vehicle_id"])
    d = moves_run.vehicle_daily.join(v[["weight", "leaking"]], on=["group", "vehicle_id"])
    shares = {g.name: g.moves.leak_share for g in moves_run.scenario.groups}
    c = moves_run.comparison.set_index(["group", "day"])
    checked = 0
    for (group, day), rows in d.groupby(["group", "day"], observed=True):
        k = shares[str(group)]
        leak = rows[rows.leaking]
        expected = float((leak.weight * (leak.tvv_g - k * leak.tvg_g)).sum() / rows.weight.sum())
        assert c.loc[(group, day), "leak_canister_tvv_g"] == pytest.approx(expected, rel=1e-9,
                                                                           abs=1e-12)
        checked += expected > 0
    assert checked > 0


def test_gap_split_adds_up_and_names_each_part(moves_run):
    from fleetsim.summary_text import gap_split

    split = gap_split(moves_run.comparison, ["fleet", "fleet/MY1982"]).set_index("group")
    steps = ["leakers' canisters", "averaging", "MOVES' algorithm", "MOVES' scaling"]
    np.testing.assert_allclose(split["per-vehicle"] + split[steps].sum(axis=1),
                               split["aggregate"], rtol=1e-12)
    # MY1982: 10.7 % diesel, so MOVES' scaled vehicle (65 g of canister) vents differently.
    assert abs(split.loc["fleet/MY1982", "MOVES' scaling"]) > 1e-6
