"""MOVES' own number: its soak weights and HourlyTVV (issue 32, items 1–3 and 5).

The weights are held to a real MOVES5 run's own tables (``tests/data/moves_run``, Washtenaw MI,
August 2020, source type 21: MOVES' coldSoakInitialHourFraction and sampleVehicleSoaking), and
the HourlyTVV that fleetsim's MOVES convention computes is held to an SQL of its own, written from
MOVES5's MultidayTankVaporVentingCalculator.sql (TVV-2 to TVV-7) and run in MariaDB on MOVES'
own weight tables: no fleetsim code computes the reference.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.aggregate.average import AverageVehicle
from fleetsim.aggregate.moves import moves_day, moves_hourly_tvv, peak_hours
from fleetsim.moves import soak_weights as sw
from fleetsim.physics.published import MOVES_T0, MOVES_T1, MOVES_T2
from fleetsim.scenario import parse_scenario

from .test_mariadb import db  # noqa: F401 - the throwaway MariaDB server

RUN = Path(__file__).parent / "data" / "moves_run"


def run_table(name: str) -> pd.DataFrame:
    return pd.read_csv(RUN / f"{name}.csv")


def zone_month():
    """The run's ambient and cold-soak tank temperatures [°F] by hourID − 1."""
    ambient = run_table("zonemonthhour").sort_values("hourID").temperature.to_numpy()
    cold = run_table("coldsoaktanktemperature").sort_values("hourID")
    return ambient, cold.coldSoakTankTemperature.to_numpy()


@pytest.fixture(scope="module")
def weights():
    return sw.soak_weights(*zone_month(), source_type=21)


def test_soak_day_1_weights_are_movess_cold_soak_initial_hour_fractions(weights):
    moves = run_table("coldsoakinitialhourfraction")
    theirs = {(r.hourDayID, r.initialHourDayID): r.coldSoakInitialHourFraction
              for r in moves.itertuples()}
    ours = {((h + 1) * 10 + d, (i + 1) * 10 + d): w.initial[h, i]
            for d, w in weights.items() for h, i in zip(*np.nonzero(w.initial))}
    assert len(theirs) == 534
    assert set(ours) == set(theirs)  # the same (hour, initial hour) pairs, none more
    worst = max(abs(ours[k] - theirs[k]) for k in theirs)
    assert worst < 6e-7  # MOVES' table as the snapshot stores it: 6 decimals


def test_soak_days_0_to_5_are_movess_sample_vehicle_soaking():
    moves = run_table("samplevehiclesoaking")
    days, trips, basis = sw._sample()
    for day_id, mine in moves.groupby("dayID"):
        vehicles = days[days.dayID == day_id].vehID.to_numpy()
        ours = sw.soaking_fractions(vehicles, trips[trips.dayID == day_id], basis[day_id])
        theirs = np.zeros((6, 24))
        theirs[mine.soakDayID, mine.hourID - 1] = mine.soakFraction
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)


def test_movess_weights_count_the_long_parked_twice(weights):
    # MOVES' own tables: soak day 1's shares of an hour sum to 1 over its initial hours, and
    # TVV-7 adds soak days 2..5 on top; the sum is what MOVES weights each hour by.
    csihf = run_table("coldsoakinitialhourfraction")
    svs = run_table("samplevehiclesoaking")
    day1 = csihf.groupby("hourDayID").coldSoakInitialHourFraction.sum()
    later = svs[svs.soakDayID >= 2].groupby(["dayID", "hourID"]).soakFraction.sum()
    for d, w in weights.items():
        theirs = np.array([day1[(h + 1) * 10 + d] + later[(d, h + 1)] for h in range(24)])
        np.testing.assert_allclose(w.total(), theirs, atol=1e-5)
        assert np.all(theirs > 1.1)


def test_trips_on_the_hour_take_movess_hour_id():
    # MOVES' trip table places a trip that starts at minute 60·k in hourID k, not k + 1; MOVES'
    # TTG-2 splits it from there (its first hour ends at (k + 1)·60, its next starts a minute on).
    trips = pd.DataFrame({"vehID": [1, 1], "dayID": [5, 5], "tripID": [0, 1], "hourID": [1, 11],
                          "priorTripID": [np.nan, np.nan], "keyontime": [np.nan, 660.0],
                          "keyOffTime": [-30, 730], "tripType": ["M", "F"]})
    rows = sw.trips_by_hour(trips)
    assert [(r[4], r[5], r[6], r[7], r[8], r[9]) for r in rows] == [
        (11, 660, 720, 720, 1, 0), (12, 721, 730, 780, 0, 1)]


# ---- HourlyTVV from MOVES' SQL ---------------------------------------------------------------

#: MOVES' TankVaporGenCoeffs (MOVES5 default database; shared/moves/tankvaporgencoeffs.csv).
TVG_COEFFS = [(0, "H", 0.00518, 0.2649, 0.0461), (0, "L", 0.00817, 0.2357, 0.0409),
              (10, "H", 0.00665, 0.2228, 0.0474), (10, "L", 0.00875, 0.2056, 0.043)]


def _root(h, x: str) -> str:
    """The positive root of MOVES' hyperbola in X as SQL, floored at 0 (MOVES' tvvEquation)."""
    a, b, c, d, e, f = (float(v) for v in h.coefficients)
    p, q = f"({b}*{x}+{e})", f"({a}*power({x},2)+{d}*{x}+{f})"
    return f"greatest(0,(-{p}+sqrt(power({p},2)-4*{c}*{q}))/(2*{c}))"


def movess_hourly_tvv(db, vehicle: dict, day_id: int, tables=None) -> np.ndarray:  # noqa: F811
    """HourlyTVV of one dayID [g], TVV-2 to TVV-7 of MultidayTankVaporVentingCalculator.sql
    for one average vehicle, on MOVES' own ColdSoakInitialHourFraction and sampleVehicleSoaking
    (``tables``: other such tables, for a source type of its own weights)."""
    v = vehicle
    weights, soaking = tables if tables is not None else (
        run_table("coldsoakinitialhourfraction"), run_table("samplevehiclesoaking"))
    cold = run_table("coldsoaktanktemperature")
    values = lambda rows: ",".join("(" + ",".join(repr(x) for x in r) + ")" for r in rows)  # noqa: E731
    hours = [(h * 10 + d, h, d) for h in range(1, 25) for d in (2, 5)]
    text = f"""
    DROP DATABASE IF EXISTS tvv; CREATE DATABASE tvv; USE tvv;
    CREATE TABLE HourDay (hourDayID int, hourID int, dayID int);
    INSERT INTO HourDay VALUES {values(hours)};
    CREATE TABLE CSIHF (soakDayID int, hourDayID int, initialHourDayID int, f double);
    INSERT INTO CSIHF VALUES {values((1, int(r.hourDayID), int(r.initialHourDayID),
                                      float(r.coldSoakInitialHourFraction))
                                     for r in weights.itertuples())};
    CREATE TABLE SVS (soakDayID int, dayID int, hourID int, soakFraction double);
    INSERT INTO SVS VALUES {values((int(r.soakDayID), int(r.dayID), int(r.hourID),
                                    float(r.soakFraction)) for r in soaking.itertuples())};
    CREATE TABLE CSTT (hourID int, t float);
    INSERT INTO CSTT VALUES {values((int(r.hourID), float(r.coldSoakTankTemperature))
                                    for r in cold.itertuples())};
    CREATE TABLE Coeffs (ethanolLevelID int, altitude char(1), a double, b double, c double);
    INSERT INTO Coeffs VALUES {values(TVG_COEFFS)};
    -- TVV-2
    CREATE TABLE Peak SELECT 999-mod(max(round(t,2)*100000+(999-hourID)),1000) AS peakHourID
      FROM CSTT;
    -- TVV-3: tank vapor generated from the initial hour's temperature to the hour's
    CREATE TABLE TVGHL SELECT co.altitude, ihf.hourDayID, ihf.initialHourDayID, co.ethanolLevelID,
      CASE WHEN t1.t >= t2.t THEN 0.0 ELSE {v['headspace_gal']}*(co.a*exp(co.b*{v['rvp_psi']})
        *(exp(co.c*t2.t)-exp(co.c*t1.t))) END AS tvg
      FROM Coeffs co, CSIHF ihf
      JOIN HourDay hd ON hd.hourDayID=ihf.hourDayID
      JOIN HourDay ihd ON ihd.hourDayID=ihf.initialHourDayID
      JOIN Peak ph JOIN CSTT t2 ON t2.hourID=hd.hourID JOIN CSTT t1 ON t1.hourID=ihd.hourID
      WHERE (ihf.hourDayID <> ihf.initialHourDayID
             OR (hd.hourID=1 AND ihd.hourID=1 AND hd.dayID=ihd.dayID))
        AND hd.hourID <= ph.peakHourID AND ihf.f > 0;
    CREATE TABLE TVGP SELECT lo.hourDayID, lo.initialHourDayID, lo.ethanolLevelID,
      greatest((({v['pressure_inhg']}-29.069)/(24.087-29.069))*(hi.tvg-lo.tvg)+lo.tvg,0) AS tvg
      FROM TVGHL lo JOIN TVGHL hi USING (hourDayID, initialHourDayID, ethanolLevelID)
      WHERE lo.altitude='L' AND hi.altitude='H';
    -- TVV-4: ethanol weighted, cumulative to hourly, then the soak days' X
    CREATE TABLE EWT SELECT t0.hourDayID, floor(t0.hourDayID/10) AS hourID,
      mod(t0.hourDayID,10) AS dayID, t0.initialHourDayID,
      t10.tvg*(least(10.0,{v['ethanol_pct']})/10.0)
        +t0.tvg*(1.0-least(10.0,{v['ethanol_pct']})/10.0) AS tvg
      FROM TVGP t0 JOIN TVGP t10 USING (hourDayID, initialHourDayID)
      WHERE t0.ethanolLevelID=0 AND t10.ethanolLevelID=10;
    CREATE TABLE EW SELECT h.hourDayID, h.hourID, h.dayID, h.initialHourDayID,
      greatest(0,h.tvg-coalesce(hm1.tvg,0)) AS tvg
      FROM EWT h LEFT JOIN EWT hm1 ON hm1.hourID=h.hourID-1 AND hm1.dayID=h.dayID
        AND hm1.initialHourDayID=h.initialHourDayID;
    CREATE TABLE EW2 SELECT * FROM EW;
    CREATE TABLE SumIH SELECT e.hourDayID, e.initialHourDayID, sum(e2.tvg) AS s
      FROM EW e JOIN HourDay ihd ON ihd.hourDayID=e.initialHourDayID
      JOIN EW2 e2 ON e2.initialHourDayID=e.initialHourDayID AND e2.dayID=e.dayID
        AND e2.hourID>=ihd.hourID AND e2.hourID<=e.hourID
      GROUP BY e.hourDayID, e.initialHourDayID;
    CREATE TABLE SumI24 SELECT e.hourDayID, e.initialHourDayID, sum(e2.tvg) AS s
      FROM EW e JOIN EW2 e2 ON e2.initialHourDayID=e.initialHourDayID AND e2.dayID=e.dayID
      GROUP BY e.hourDayID, e.initialHourDayID;
    CREATE TABLE Sum1H SELECT e.hourDayID, e.initialHourDayID, sum(e2.tvg) AS s
      FROM EW e JOIN EW2 e2 ON e2.dayID=e.dayID AND e2.hourID<=e.hourID
        AND e2.initialHourDayID=10+e.dayID
      GROUP BY e.hourDayID, e.initialHourDayID;
    CREATE TABLE SumH24 SELECT e.hourDayID, e.initialHourDayID, sum(e2.tvg) AS s
      FROM EW e JOIN EW2 e2 ON e2.initialHourDayID=e.initialHourDayID AND e2.dayID=e.dayID
        AND e2.hourID>e.hourID
      GROUP BY e.hourDayID, e.initialHourDayID;
    CREATE TABLE TVG (soakDayID int, hourDayID int, initialHourDayID int, TVGdaily double,
      Xn double, s1h double, sh24 double);
    INSERT INTO TVG SELECT 1, e.hourDayID, e.initialHourDayID, sih.s, sih.s, s1h.s,
      coalesce(sh24.s,0) FROM EW e
      JOIN Sum1H s1h USING (hourDayID, initialHourDayID)
      JOIN SumIH sih USING (hourDayID, initialHourDayID)
      LEFT JOIN SumH24 sh24 USING (hourDayID, initialHourDayID);
    INSERT INTO TVG SELECT 2, e.hourDayID, e.initialHourDayID, TVGdaily,
      (1-{v['bp']})*least(si24.s,{v['k_bar_g']})+s1h, s1h, sh24 FROM TVG e
      JOIN SumI24 si24 USING (hourDayID, initialHourDayID) WHERE soakDayID=1;
    """
    for n in (3, 4, 5):
        text += f"""
    CREATE TEMPORARY TABLE Prev SELECT * FROM TVG WHERE soakDayID={n - 1};
    INSERT INTO TVG SELECT {n}, hourDayID, initialHourDayID, TVGdaily,
      (1-{v['bp']})*least(Xn+sh24,{v['k_bar_g']})+s1h, s1h, sh24 FROM Prev;
    DROP TEMPORARY TABLE Prev;"""
    lf, k = v["leak"]
    text += f"""
    -- TVV-5: cumulative TVV (MOVES' leak blend on the day's TVG), TVV-6: hourly
    CREATE TABLE CTV SELECT t.soakDayID, hd.dayID, hd.hourID, t.initialHourDayID,
      {v['share']}*greatest(0.0,(1.0-{lf})*{_root(v['curve'], 'Xn')}+{lf}*{k}*TVGdaily) AS tvv,
      mod(hd.hourID-1-1+24,24)+1 AS priorHourID
      FROM TVG t JOIN HourDay hd ON hd.hourDayID=t.hourDayID;
    CREATE TABLE CTV2 SELECT * FROM CTV;
    CREATE TABLE UHT SELECT c1.soakDayID, c1.hourID*10+c1.dayID AS hourDayID, c1.initialHourDayID,
      CASE WHEN t1.t <= t2.t THEN 0.0 ELSE greatest(0,c1.tvv-coalesce(c2.tvv,0.0)) END AS tvv
      FROM CTV c1 LEFT JOIN CTV2 c2 ON c2.soakDayID=c1.soakDayID
        AND c2.initialHourDayID=c1.initialHourDayID AND c2.hourID=c1.priorHourID
        AND c2.dayID=c1.dayID
      LEFT JOIN CSTT t1 ON t1.hourID=c1.hourID LEFT JOIN CSTT t2 ON t2.hourID=c1.priorHourID;
    -- TVV-7: MOVES' weights (soak days 2..5 from the hour-1 soak), then the tail
    INSERT INTO CSIHF SELECT s.soakDayID, hd.hourDayID, ihd.hourDayID, s.soakFraction
      FROM SVS s JOIN HourDay hd ON hd.hourID=s.hourID AND hd.dayID=s.dayID
      JOIN HourDay ihd ON ihd.hourID=1 AND ihd.dayID=s.dayID WHERE s.soakDayID > 1;
    CREATE TABLE HourlyTVV SELECT u.hourDayID, sum(u.tvv*ihf.f) AS tvv
      FROM UHT u JOIN CSIHF ihf ON ihf.soakDayID=u.soakDayID AND ihf.hourDayID=u.hourDayID
        AND ihf.initialHourDayID=u.initialHourDayID
      GROUP BY u.hourDayID;
    INSERT INTO HourlyTVV SELECT hd.hourDayID, h.tvv*CASE
        WHEN hd.hourID-ph.peakHourID >= 4 THEN 0.0005 WHEN hd.hourID-ph.peakHourID >= 3 THEN 0.004
        WHEN hd.hourID-ph.peakHourID >= 2 THEN 0.01 WHEN hd.hourID-ph.peakHourID >= 1 THEN 0.02
        END
      FROM HourlyTVV h JOIN HourDay phd ON phd.hourDayID=h.hourDayID JOIN Peak ph
      JOIN HourDay hd ON hd.hourID > ph.peakHourID AND hd.hourID < ph.peakHourID+5
        AND hd.dayID=phd.dayID
      WHERE phd.hourID=ph.peakHourID;
    SELECT floor(hourDayID/10), tvv FROM HourlyTVV WHERE mod(hourDayID,10)={day_id};
    """
    out = np.zeros(24)
    for hour, tvv in db.sql(text):
        out[int(hour) - 1] = float(tvv)
    return out


VEHICLES = {
    # MOVES' 2020 cars of a recent model year: T1, a few leakers (L1), a canister that holds
    "T1 leakers": dict(headspace_gal=11.2, k_bar_g=129.4, bp=0.224, rvp_psi=9.0, ethanol_pct=10.0,
                       pressure_inhg=29.095, curve=MOVES_T1, leak=(0.0076, 0.79), share=0.94),
    # a small canister the first day fills: the overnight cap binds on every later day
    "T0 capped": dict(headspace_gal=13.5, k_bar_g=12.0, bp=0.3, rvp_psi=10.0, ethanol_pct=0.0,
                      pressure_inhg=24.5, curve=MOVES_T0, leak=(0.0, 0.0), share=1.0),
}


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_hourly_tvv_is_movess_sql(db, weights, name):  # noqa: F811
    v = VEHICLES[name]
    vehicle = AverageVehicle(headspace_gal=v["headspace_gal"], average_capacity_g=v["k_bar_g"],
                             backpurge_fraction=v["bp"], rvp_psi=v["rvp_psi"],
                             ethanol_pct=v["ethanol_pct"])
    _, cold = zone_month()
    peak = int(peak_hours(cold[None, :])[0])
    for day_id in (2, 5):
        day = moves_day(vehicle, cold, peak, weights[day_id], pressure_inhg=v["pressure_inhg"])
        ours = v["share"] * moves_hourly_tvv(day, v["curve"], v["leak"] if v["leak"][0] else
                                             None)["tvv_g"]
        theirs = movess_hourly_tvv(db, v, day_id)
        assert theirs.sum() > 0.01
        # MOVES' weights as the snapshot stores them (6 decimals) against fleetsim's own.
        np.testing.assert_allclose(ours, theirs, rtol=1e-3, atol=1e-9)


# ---- the run ---------------------------------------------------------------------------------

def washtenaw(n: int, spin_up: int, days: int = 3, population: int | None = None) -> str:
    """The Washtenaw August 2020 cars on MOVES' sample days from a Friday (``population``: the
    real fleet's, for its inventories and movesOutput rows)."""
    return textwrap.dedent(f"""
        [scenario]
        name = "washtenaw"
        seed = 5
        days = {days}
        [environment]
        moves_zone = {{ county = "26161", month = 8 }}
        tank_temperature = "moves-cold-soak"
        pressure_inhg = 29.095
        [fuel]
        rvp_psi = 9.0
        ethanol_pct = 10.0
        [activity]
        source = "moves-sample"
        first_day = "friday"
        spin_up_days = {spin_up}
        [aggregate]
        convention = "moves"
        [analysis]
        fits = false
        [[groups]]
        name = "cars"
        moves_fleet = {{ source_type = 21, year = 2020 }}
        vehicles = {n}
        """) + (f"population = {population}\n" if population is not None else "")


def published_rows(folder) -> pd.DataFrame:
    h = pd.read_parquet(folder / "fleet_hourly.parquet")
    return h[h.method == "aggregate-published"].set_index(["group", "hour"]).tvv_g


#: Washtenaw's 29.095 inHg lies just outside MOVES' two altitudes: fleetsim warns, MOVES too
#: interpolates beyond them.
OUTSIDE = pytest.mark.filterwarnings("ignore:environment.pressure_inhg")


@OUTSIDE
def test_movess_method_does_not_depend_on_the_fleet_or_the_spin_up(tmp_path):
    fleetsim.run(parse_scenario(washtenaw(600, 2)), tmp_path / "a", figures=False)
    fleetsim.run(parse_scenario(washtenaw(3000, 9)), tmp_path / "b", figures=False)
    a, b = published_rows(tmp_path / "a"), published_rows(tmp_path / "b")
    # Each model year's (a whole fleet's rows weight its model years by the vehicles drawn).
    common = [k for k in a.index.intersection(b.index) if "/MY" in k[0]]
    assert len(common) > 24 * 3 * 10  # many model years in both
    np.testing.assert_allclose(a[common], b[common], rtol=1e-12, atol=0)
    # Friday (weekday) then the weekend: each day is MOVES' HourlyTVV of its own dayID.
    one = a.xs("cars/MY2015")
    by_day = one.to_numpy().reshape(3, 24)
    assert by_day[1].sum() != pytest.approx(by_day[0].sum(), rel=1e-6)
    np.testing.assert_allclose(by_day[1], by_day[2], rtol=1e-12)


@OUTSIDE
def test_the_runs_movess_method_is_movess_sql(db, tmp_path):  # noqa: F811
    fleetsim.run(parse_scenario(washtenaw(800, 1, days=1)), tmp_path / "r", figures=False)
    avg = pd.read_parquet(tmp_path / "r" / "average_vehicles.parquet")
    rows = published_rows(tmp_path / "r")
    coeffs = pd.read_csv(Path(sw.__file__).parent / "data" / "cumtvvcoeffs.csv")
    for my in (2020, 2012):
        group = f"cars/MY{my}"
        v = avg[(avg.group == group) & (avg.convention == "moves")].iloc[0]
        row = coeffs[(coeffs.regClassID == 20) & (coeffs.modelYearGroupID == my)
                     & (coeffs.ageGroupID == (3 if my == 2020 else 809))].iloc[0]
        assert row.tvvEquation == "T1"
        k = {"L1": 0.79, "L2": 0.796, "L3": 0.524}[row.leakEquation]
        vehicle = dict(headspace_gal=v.headspace_gal, k_bar_g=v.canister_g,
                       bp=v.backpurge_fraction, rvp_psi=9.0, ethanol_pct=10.0,
                       pressure_inhg=29.095, curve=MOVES_T1, leak=(v.leak_fraction, k),
                       share=v.gasoline_share)
        theirs = movess_hourly_tvv(db, vehicle, 5)  # day 1 is a Friday
        np.testing.assert_allclose(rows.xs(group).to_numpy(), theirs, rtol=1e-3, atol=1e-9)


# ---- passenger trucks' own sample days (issue 32, item 9) ---------------------------------

def test_passenger_trucks_take_their_own_sample_days_and_soak_chain():
    from fleetsim.moves.sample_days import moves_sample, sample_source_type, soak_chain

    days = pd.read_csv(sw.__file__.replace("soak_weights.py", "data/samplevehicleday.csv"))
    trips = pd.read_csv(sw.__file__.replace("soak_weights.py", "data/samplevehicletrip.csv"))
    basis = pd.read_csv(sw.__file__.replace("soak_weights.py",
                                            "data/samplevehiclesoakingdaybasis.csv"))
    assert (sample_source_type(31), sample_source_type(32)) == (31, 21)  # 32's not shipped
    trucks = days[days.sourceTypeID == 31]
    assert len(trucks) == 1205
    for day_id in (2, 5):
        mine = trucks[trucks.dayID == day_id]
        started = trips[trips.keyontime.notna()].merge(mine[["vehID", "dayID"]]).vehID.nunique()
        f1 = 1 - started / len(mine)
        assert moves_sample(31)[day_id].no_start_share == pytest.approx(f1, rel=1e-12)
        # MOVES' FillSampleVehicleSoaking: F1 from the sample, Fn = max(F(n-1), basis Fn)
        expected = [f1]
        for n in (2, 3, 4, 5):
            b = basis[(basis.dayID == day_id) & (basis.soakDayID == n)].F.iloc[0]
            expected.append(max(expected[-1], b))
        assert soak_chain(day_id, 31).f == pytest.approx(tuple(expected), rel=1e-12)
        assert soak_chain(day_id, 31).f[0] != pytest.approx(soak_chain(day_id, 21).f[0])
        n_trips = len(trips[trips.keyontime.notna()].merge(mine[["vehID", "dayID"]]))
        assert len(moves_sample(31)[day_id].start_min) == n_trips


def test_a_truck_group_drives_the_trucks_sample(tmp_path):
    from fleetsim.activity import moves_sample_trips
    from fleetsim.moves.sample_days import moves_sample

    trucks = moves_sample(31)[5]
    minutes = set(np.round(trucks.start_min).astype(int))
    cars = set(np.round(moves_sample(21)[5].start_min).astype(int))
    _, run = moves_sample_trips(3, 0, 0, 4000, 1, "monday", 0, source_type=31)
    drawn = np.round(run.start_h * 60).astype(int) % 1440
    assert set(drawn) <= minutes and not set(drawn) <= cars


def test_trucks_weights_are_movess_rule_on_the_trucks_sample():
    ambient, cold = zone_month()
    cars, trucks = sw.soak_weights(ambient, cold, 21), sw.soak_weights(ambient, cold, 31)
    for d in (2, 5):
        np.testing.assert_allclose(trucks[d].initial.sum(axis=1), 1.0, atol=1e-12)
        assert np.abs(trucks[d].initial - cars[d].initial).max() > 1e-3


# ---- several regClasses: MOVES' TVV-5 regClass by regClass -----------------------------------

def weight_tables(weights) -> tuple[pd.DataFrame, pd.DataFrame]:
    """MOVES' ColdSoakInitialHourFraction and sampleVehicleSoaking rows of fleetsim's weights."""
    csihf, svs = [], []
    for d, w in weights.items():
        for h, i in zip(*np.nonzero(w.initial)):
            csihf.append(((h + 1) * 10 + d, (i + 1) * 10 + d, w.initial[h, i]))
        for n in range(2, 6):
            svs += [(n, d, h + 1, w.days[n - 2, h]) for h in range(24)]
    return (pd.DataFrame(csihf, columns=["hourDayID", "initialHourDayID",
                                         "coldSoakInitialHourFraction"]),
            pd.DataFrame(svs, columns=["soakDayID", "dayID", "hourID", "soakFraction"]))


@OUTSIDE
def test_a_model_year_of_two_regclasses_is_movess_sql_regclass_by_regclass(db, tmp_path):  # noqa: F811
    """Light commercial trucks (32) of 2005 and 2007 are regClass 30 (T1) and 41 (T2), each
    with its leak fraction: MOVES vents each regClass on its own equation with its own
    stmyTVVEquations leak fraction (lf × regClassFraction) and weights it by its fraction; the
    run's movesOutput rows hold each regClass's own HourlyTVV."""
    text = washtenaw(800, 1, days=1, population=50_000).replace("source_type = 21",
                                                                "source_type = 32")
    fleetsim.run(parse_scenario(text), tmp_path / "r", figures=False)
    out = pd.read_parquet(tmp_path / "r" / "moves_output.parquet")
    out = out[out.method == "aggregate-published"]
    avg = pd.read_parquet(tmp_path / "r" / "average_vehicles.parquet")
    rows = published_rows(tmp_path / "r")
    coeffs = pd.read_csv(Path(sw.__file__).parent / "data" / "cumtvvcoeffs.csv")
    svp = pd.read_csv(Path(sw.__file__).parent / "data" / "samplevehiclepopulation.csv")
    tables = weight_tables(sw.soak_weights(*zone_month(), source_type=32))
    curves = {"T1": MOVES_T1, "T2": MOVES_T2}
    for my, age_group in ((2005, 1519), (2007, 1014)):
        group = f"cars/MY{my}"
        v = avg[(avg.group == group) & (avg.convention == "moves")].iloc[0]
        mine = svp[(svp.sourceTypeID == 32) & (svp.modelYearID == my) & (svp.fuelTypeID == 1)]
        fractions = mine.groupby("regClassID").stmyFraction.sum()
        assert list(fractions.index) == [30, 41]
        theirs = np.zeros(24)
        for reg, f in fractions.items():
            row = coeffs[(coeffs.regClassID == reg) & (coeffs.ageGroupID == age_group)
                         & (coeffs.polProcessID == 112)
                         & (coeffs.modelYearGroupID // 10000 <= my)
                         & (my <= coeffs.modelYearGroupID % 10000)].iloc[0]
            assert row.leakEquation == "L3" and row.leakFraction > 0
            vehicle = dict(headspace_gal=v.headspace_gal, k_bar_g=v.canister_g,
                           bp=v.backpurge_fraction, rvp_psi=9.0, ethanol_pct=10.0,
                           pressure_inhg=29.095, curve=curves[row.tvvEquation],
                           leak=(f * row.leakFraction, 0.524), share=f)  # L3: k = 0.524
            own = movess_hourly_tvv(db, vehicle, 5, tables)  # day 1 is a Friday
            theirs += own
            mine_rows = out[(out.modelYearID == my) & (out.regClassID == reg)
                            & (out.dayID == 5)].sort_values("hourID")
            np.testing.assert_allclose(mine_rows.hourlyTVV, own, rtol=1e-3, atol=1e-9)
        np.testing.assert_allclose(rows.xs(group).to_numpy(), theirs, rtol=1e-3, atol=1e-9)
