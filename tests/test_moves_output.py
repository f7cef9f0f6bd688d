"""MOVES' final weighting (issue 32, item 6) and MOVESOutput in a MOVES database (issue 33, item 4).

The cold-soak opModeFraction is held to a real MOVES5 run's SoakActivityFraction
(``tests/data/moves_run``); moves_output's emissionQuant of MOVES' method to an SQL of this
file's own, TVV-8 and TVV-9 of MOVES5's MultidayTankVaporVentingCalculator.sql, run in MariaDB on
the run's HourlyTVV and MOVES' sampleVehiclePopulation; the per-vehicle rows to the run's
inventory; and the export to a MOVESOutput table made from MOVES' CreateOutput.sql.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.cli import main
from fleetsim.moves import soak_weights as sw
from fleetsim.scenario import parse_scenario

from .test_mariadb import db  # noqa: F401 - the throwaway MariaDB server
from .test_moves_soak_weights import OUTSIDE, run_table, washtenaw, zone_month

MOVES_DATA = Path(sw.__file__).parent / "data"
POPULATION = 250_000


def test_the_cold_soak_opmode_fraction_is_movess_soak_activity_fraction():
    # MOVES' TTG-6 on its own sample, the zone-month's temperatures: a real MOVES run's table.
    ours = sw.cold_soak_activity(*zone_month(), source_type=21)
    for r in run_table("soakactivityfraction").itertuples():
        hour, day_id = divmod(r.hourDayID, 10)
        cold = ours[day_id].cold_soak[hour - 1]
        want = cold if r.opModeID == 151 else 1.0 - cold
        assert want == pytest.approx(r.soakActivityFraction, abs=1e-6)  # MOVES' FLOAT, 6 digits


def test_the_parked_share_is_what_the_sample_does_not_drive():
    # Independently: every sample vehicle-day of the dayID is 24 × 60 minutes, of which the
    # trips' minutes are driven; MOVES' hour split drops one minute at each hour a trip runs
    # into (a later hour starts at the minute after the last one's end).
    days, trips, _ = sw._sample(21)
    ours = sw.cold_soak_activity(*zone_month(), source_type=21)
    for day_id, mine in days.groupby("dayID"):
        t = trips[(trips.dayID == day_id) & trips.keyontime.notna()]
        on, off = t.keyontime.to_numpy(), t.keyOffTime.to_numpy()
        crossings = np.maximum(0, np.ceil(off / 60) - np.floor(on / 60) - 1).sum()
        driven = (off - on).sum()
        ours_driven = ((1.0 - ours[day_id].parked) * 60 * len(mine)).sum()
        assert driven - crossings - 1 <= ours_driven + 1e-6
        assert ours_driven <= driven + 1e-6


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fleetsim.run(parse_scenario(washtenaw(600, 1, days=2, population=POPULATION)),
                            tmp_path_factory.mktemp("mo") / "run", figures=False)


def test_moves_output_has_movess_keys(run):
    out = run.moves_output
    assert list(out.columns[:13]) == [
        "yearID", "monthID", "dayID", "hourID", "stateID", "countyID", "zoneID", "pollutantID",
        "processID", "sourceTypeID", "regClassID", "fuelTypeID", "modelYearID"]
    one = out.iloc[0]
    assert (one.yearID, one.monthID, one.stateID, one.countyID, one.zoneID, one.pollutantID,
            one.processID, one.sourceTypeID) == (2020, 8, 26, 26161, 261610, 1, 12, 21)
    assert set(out.dayID) == {5, 2}  # Friday, then Saturday
    assert set(out.hourID) == set(range(1, 25))
    assert set(out.fuelTypeID) <= {1, 5} and set(out.regClassID) == {20}


def movess_tvv8_tvv9(db, hourly: pd.DataFrame, factors: pd.DataFrame, year: int):  # noqa: F811
    """emissionQuant by (modelYearID, dayID, hourID, regClassID) as MOVES' TVV-8/9 compute it:
    WeightedMeanBaseRate = Σ sourceBinActivityFraction × hourlyTVV over the source bins (each
    sampleVehiclePopulation row a bin), then × sourceHours × opModeFraction."""
    svp = pd.read_csv(MOVES_DATA / "samplevehiclepopulation.csv")
    svp = svp[(svp.sourceTypeID == 21) & (svp.stmyFraction > 0)].reset_index(drop=True)
    values = lambda rows: ",".join("(" + ",".join(repr(x) for x in r) + ")" for r in rows)  # noqa: E731
    text = f"""
    DROP DATABASE IF EXISTS tvv89; CREATE DATABASE tvv89; USE tvv89;
    CREATE TABLE HourlyTVV (regClassID int, ageID int, polProcessID int, hourDayID int,
      monthID int, sourceTypeID int, fuelTypeID int, hourlyTVV double);
    INSERT INTO HourlyTVV VALUES {values((20, year - int(r.modelYearID), 112,
                                          int(r.hourID) * 10 + int(r.dayID), 8, 21, 1,
                                          float(r.hourlyTVV)) for r in hourly.itertuples())};
    CREATE TABLE SourceTypeModelYear (sourceTypeModelYearID int, modelYearID int,
      sourceTypeID int);
    INSERT INTO SourceTypeModelYear VALUES {values((int(m) * 100 + 21, int(m), 21)
                                                   for m in svp.modelYearID.unique())};
    CREATE TABLE SourceBin (sourceBinID bigint, fuelTypeID int, regClassID int,
      modelYearGroupID int);
    INSERT INTO SourceBin VALUES {values((i, int(r.fuelTypeID), int(r.regClassID), 0)
                                         for i, r in svp.iterrows())};
    CREATE TABLE SourceBinDistribution (sourceTypeModelYearID int, polProcessID int,
      sourceBinID bigint, sourceBinActivityFraction double);
    INSERT INTO SourceBinDistribution VALUES {values((int(r.modelYearID) * 100 + 21, 112, i,
                                                      float(r.stmyFraction))
                                                     for i, r in svp.iterrows())};
    CREATE TABLE FuelType (fuelTypeID int, subjectToEvapCalculations char(1));
    INSERT INTO FuelType VALUES (1,'Y'),(2,'N'),(5,'Y'),(9,'N');
    CREATE TABLE PollutantProcessModelYear (polProcessID int, modelYearID int,
      modelYearGroupID int);
    INSERT INTO PollutantProcessModelYear VALUES {values((112, int(m), 0)
                                                         for m in svp.modelYearID.unique())};
    CREATE TABLE SourceHours (hourDayID int, monthID int, ageID int, sourceTypeID int,
      sourceHours double);
    INSERT INTO SourceHours VALUES {values((int(r.hourID) * 10 + int(r.dayID), 8,
                                            year - int(r.modelYearID), 21, float(r.sourceHours))
                                           for r in factors.itertuples())};
    CREATE TABLE OpModeDistribution (sourceTypeID int, hourDayID int, polProcessID int,
      opModeID int, opModeFraction double);
    INSERT INTO OpModeDistribution VALUES {values(
        (21, int(h) * 10 + int(d), 112, 151, float(f)) for (h, d), f in
        factors.groupby(["hourID", "dayID"]).opModeFraction.first().items())};
    CREATE TABLE HourDay (hourDayID int, hourID int, dayID int);
    INSERT INTO HourDay VALUES {values((h * 10 + d, h, d) for h in range(1, 25) for d in (2, 5))};
    -- TVV-8, section WithRegClassID, for cold soak (opModeID 151)
    CREATE TABLE WeightedMeanBaseRate
    SELECT htvv.polProcessID, htvv.sourceTypeID, sb.regClassID, sb.fuelTypeID, htvv.monthID,
      htvv.hourDayID, stmy.modelYearID, 151 AS opModeID,
      SUM(sourceBinActivityFraction*hourlyTVV) AS weightedMeanBaseRate
    FROM HourlyTVV htvv
    INNER JOIN SourceTypeModelYear stmy ON (stmy.modelYearID={year}-htvv.ageID
      AND stmy.sourceTypeID=htvv.sourceTypeID)
    INNER JOIN SourceBinDistribution sbd ON (sbd.sourceTypeModelYearID=stmy.sourceTypeModelYearID
      AND sbd.polProcessID=htvv.polProcessID)
    INNER JOIN SourceBin sb ON (sb.sourceBinID=sbd.sourceBinID AND sb.fuelTypeID=htvv.fuelTypeID
      AND sb.regClassID=htvv.regClassID)
    INNER JOIN FuelType ON (FuelType.fuelTypeID = sb.fuelTypeID AND subjectToEvapCalculations='Y')
    INNER JOIN PollutantProcessModelYear ppmy ON (ppmy.polProcessID=sbd.polProcessID
      AND ppmy.modelYearID=stmy.modelYearID AND ppmy.modelYearGroupID=sb.modelYearGroupID)
    GROUP BY htvv.polProcessID, htvv.sourceTypeID, sb.regClassID, sb.fuelTypeID, htvv.monthID,
      htvv.hourDayID, stmy.modelYearID;
    -- TVV-9: emissionQuant = weightedMeanBaseRate × sourceHours × opModeFraction
    SELECT w.modelYearID, hd.dayID, hd.hourID, w.regClassID,
      w.weightedMeanBaseRate*sh.sourceHours*omd.opModeFraction
    FROM WeightedMeanBaseRate w
    INNER JOIN SourceHours sh ON (sh.hourDayID=w.hourDayID AND sh.monthID=w.monthID
      AND sh.ageID={year}-w.modelYearID AND sh.sourceTypeID=w.sourceTypeID)
    INNER JOIN OpModeDistribution omd ON (omd.sourceTypeID=sh.sourceTypeID
      AND omd.hourDayID=w.hourDayID AND omd.polProcessID=w.polProcessID
      AND omd.opModeID=w.opModeID)
    INNER JOIN HourDay hd ON (hd.hourDayID=omd.hourDayID);
    """
    rows = db.sql(text, None)
    return {(int(m), int(d), int(h), int(rc)): float(q) for m, d, h, rc, q in rows}


@OUTSIDE
def test_movess_method_is_movess_tvv8_and_tvv9_sql(db, run):  # noqa: F811
    out = run.moves_output
    mine = out[out.method == "aggregate-published"]
    assert mine[["hourlyTVV", "sourceHours", "opModeFraction"]].notna().all().all()
    # MOVES' HourlyTVV, independently of moves_output: fleet_hourly's aggregate-published per
    # model year and hour is MOVES' (tests/test_moves_soak_weights.py), for cars' one gasoline
    # regClass (20), whose fraction MOVES' convention weighted it by.
    hourly = run.fleet_hourly
    hourly = hourly[(hourly.method == "aggregate-published") & hourly.group.str.contains("/MY")]
    hourly = hourly.assign(modelYearID=hourly.group.str[-4:].astype(int),
                           dayID=np.where(hourly.day == 1, 5, 2), hourID=hourly.moves_hour_id,
                           hourlyTVV=hourly.tvv_g)
    theirs = movess_tvv8_tvv9(db, hourly, mine, 2020)
    ours = {(int(r.modelYearID), int(r.dayID), int(r.hourID), int(r.regClassID)):
            r.emissionQuant for r in mine.itertuples()}
    assert set(ours) == set(theirs) and len(ours) > 24 * 2 * 30
    worst = max(abs(ours[k] - theirs[k]) / max(abs(theirs[k]), 1e-9) for k in theirs)
    assert worst < 1e-9, worst
    assert sum(theirs.values()) > 0


def test_movess_factors_are_movess_rules(run):
    out = run.moves_output
    mine = out[out.method == "aggregate-published"]
    svp = pd.read_csv(MOVES_DATA / "samplevehiclepopulation.csv")
    svp = svp[(svp.sourceTypeID == 21) & (svp.fuelTypeID == 1) & (svp.regClassID == 20)]
    sbaf = svp.groupby("modelYearID").stmyFraction.sum()
    np.testing.assert_allclose(mine.sourceBinActivityFraction,
                               sbaf.loc[mine.modelYearID].to_numpy(), rtol=1e-12)
    # sourceHours: the model year's population × noOfRealDays (5 weekdays, 2 weekend days) ×
    # the share of the hour parked; its population is inventory's.
    inv = run.inventory
    pop = inv[(inv.method == "per-vehicle") & (inv.day == 1) & (inv.model_year > 0)
              ].groupby("model_year").population.sum()
    parked = sw.cold_soak_activity(*zone_month(), source_type=21)  # parked: no temperature
    want = [pop[r.modelYearID] * {5: 5, 2: 2}[r.dayID] * parked[r.dayID].parked[r.hourID - 1]
            for r in mine.itertuples()]
    np.testing.assert_allclose(mine.sourceHours, want, rtol=1e-12)
    assert pop.sum() == pytest.approx(POPULATION, rel=1e-9)


def test_per_vehicle_rows_are_the_inventory_by_hour(run):
    out = run.moves_output
    mine = out[out.method == "per-vehicle"]
    assert mine[["hourlyTVV", "sourceHours"]].isna().all().all()
    inv = run.inventory
    inv = inv[(inv.method == "per-vehicle") & (inv.group != "cars") & (inv.model_year > 0)]
    for day, day_id, days in ((1, 5, 5), (2, 2, 2)):
        for fuel, name in ((1, "gasoline"), (5, "e85")):
            kg = inv[(inv.day == day) & (inv.fuel_type == name)].tvv_kg.sum()
            grams = mine[(mine.dayID == day_id) & (mine.fuelTypeID == fuel)].emissionQuant.sum()
            # The day's hourly grams share the day's fuel split, so the day sums to it.
            assert grams == pytest.approx(kg * 1000 * days, rel=1e-9), (day, fuel)


def test_no_population_no_moves_output(tmp_path):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fleetsim.run(parse_scenario(washtenaw(200, 1, days=2)),
                         tmp_path / "r", figures=False)
    assert r.moves_output is None and not (r.path / "moves_output.parquet").exists()


# --- MOVESOutput in a MOVES output database ---------------------------------------------------

def moves_output_ddl() -> str:
    """MOVESOutput as MOVES5's database/CreateOutput.sql creates it."""
    return """CREATE TABLE MOVESOutput (
        MOVESRunID SMALLINT UNSIGNED NOT NULL, iterationID SMALLINT UNSIGNED NULL DEFAULT 1,
        yearID SMALLINT UNSIGNED NULL, monthID SMALLINT UNSIGNED NULL,
        dayID SMALLINT UNSIGNED NULL, hourID SMALLINT UNSIGNED NULL,
        stateID SMALLINT UNSIGNED NULL, countyID INTEGER UNSIGNED NULL,
        zoneID INTEGER UNSIGNED NULL, linkID INTEGER UNSIGNED NULL,
        pollutantID SMALLINT UNSIGNED NULL, processID SMALLINT UNSIGNED NULL,
        sourceTypeID SMALLINT UNSIGNED NULL, regClassID SMALLINT UNSIGNED NULL,
        fuelTypeID SMALLINT UNSIGNED NULL, fuelSubTypeID SMALLINT UNSIGNED NULL,
        modelYearID SMALLINT UNSIGNED NULL, roadTypeID SMALLINT UNSIGNED NULL,
        SCC CHAR(10) NULL, engTechID SMALLINT UNSIGNED NULL, sectorID SMALLINT UNSIGNED NULL,
        hpID SMALLINT UNSIGNED NULL, emissionQuant FLOAT NULL, emissionQuantMean FLOAT NULL,
        emissionQuantSigma FLOAT NULL) ENGINE=MyISAM;"""


def test_export_writes_movesoutput_and_replaces_only_with_force(run, db, capsys):  # noqa: F811
    pytest.importorskip("pymysql")
    db.sql("DROP DATABASE IF EXISTS movesout; CREATE DATABASE movesout;")
    url = f"mariadb+pymysql://root@localhost/movesout?unix_socket={db.socket}"
    args = ["export", str(run.path), "--output-database", url]
    assert main(args) == 2  # no table: none is created
    assert "has no MOVESOutput table; fleetsim creates none" in capsys.readouterr().err
    assert db.sql("SHOW TABLES", "movesout") == []
    db.sql(moves_output_ddl(), "movesout")
    assert main(args) == 0
    mine = run.moves_output[run.moves_output.method == "per-vehicle"]
    assert f"wrote {len(mine)} per-vehicle rows into MOVESOutput" in capsys.readouterr().out
    back = db.sql("SELECT modelYearID, dayID, hourID, fuelTypeID, CAST(emissionQuant AS DOUBLE), "
                  "roadTypeID, MOVESRunID FROM MOVESOutput", "movesout")
    got = {(int(m), int(d), int(h), int(f)): float(q) for m, d, h, f, q, _, _ in back}
    want = {(int(r.modelYearID), int(r.dayID), int(r.hourID), int(r.fuelTypeID)): r.emissionQuant
            for r in mine.itertuples()}
    assert set(got) == set(want)
    for k, v in want.items():  # exactly the run's number as MOVES' FLOAT column holds it
        assert got[k] == float(np.float32(v)), k
    assert {(r[5], r[6]) for r in back} == {("1", "1")}
    # Again: refused without --force, the table as it was.
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"already holds {len(mine)} rows of MOVESRunID 1" in err
    assert db.sql("SELECT COUNT(*) FROM MOVESOutput", "movesout") == [[str(len(mine))]]
    # Another run ID, MOVES' method, then --force replaces run 1's rows.
    assert main([*args, "--moves-run-id", "2", "--method", "aggregate-published"]) == 0
    assert main([*args, "--force"]) == 0
    assert "replacing" in capsys.readouterr().out
    counts = db.sql("SELECT MOVESRunID, COUNT(*) FROM MOVESOutput GROUP BY MOVESRunID "
                    "ORDER BY MOVESRunID", "movesout")
    moves = run.moves_output[run.moves_output.method == "aggregate-published"]
    assert counts == [["1", str(len(mine))], ["2", str(len(moves))]]


def test_export_refuses_a_movesoutput_of_other_columns_and_an_unknown_method(
        run, db, capsys):  # noqa: F811
    pytest.importorskip("pymysql")
    db.sql("DROP DATABASE IF EXISTS movesbad; CREATE DATABASE movesbad; USE movesbad;"
           "CREATE TABLE MOVESOutput (MOVESRunID smallint, yearID smallint);", None)
    url = f"mariadb+pymysql://root@localhost/movesbad?unix_socket={db.socket}"
    assert main(["export", str(run.path), "--output-database", url]) == 2
    err = capsys.readouterr().err
    assert "MOVESOutput: column 2 is 'yearID', MOVES' schema has 'iterationID'" in err, err
    assert main(["export", str(run.path), "--output-database", url, "--method", "nope"]) == 2
    assert "--method: one of " in capsys.readouterr().err
    assert db.sql("SELECT COUNT(*) FROM MOVESOutput", "movesbad") == [["0"]]


def test_export_without_a_database_is_one_keyed_line(run, capsys):
    assert main(["export", str(run.path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--output-database URL (MOVESOutput)" in err


def test_emission_quant_im_is_the_i_m_path_that_tvv9_blends(tmp_path):
    """MOVES' TVV-9: emissionQuant = emissionQuantIM × IMAdjustFract + non-I/M × (1 −
    IMAdjustFract). A fleet under no program gives the two paths; under every program its
    emissionQuant is the first's emissionQuantIM, and half way it is their mean (TVV is linear in
    the leak fraction)."""
    import warnings

    quant = {}
    for coverage in (0.0, 0.5, 1.0):
        text = washtenaw(300, 1, days=1, population=POPULATION).replace(
            "source_type = 21, year = 2020", f"source_type = 21, year = 2020, "
                                             f"im_coverage = {coverage}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = fleetsim.run(parse_scenario(text), tmp_path / str(coverage), figures=False)
        out = r.moves_output
        out = out[out.method == "aggregate-published"].set_index(
            ["modelYearID", "dayID", "hourID", "regClassID"]).sort_index()
        quant[coverage] = out
    none, half, every = quant[0.0], quant[0.5], quant[1.0]
    im = none.emissionQuantIM
    assert (im != none.emissionQuant).sum() > 100  # leakFractionIM differs from leakFraction
    np.testing.assert_allclose(every.emissionQuant, im, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(every.emissionQuantIM, im, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(half.emissionQuant, 0.5 * (none.emissionQuant + im), rtol=1e-9,
                               atol=1e-12)
    per_vehicle = r.moves_output[r.moves_output.method == "per-vehicle"]
    assert per_vehicle.emissionQuantIM.isna().all()


def _activity_tables(source_hours: float = 12.5):
    """SourceHours and OpModeDistribution rows of Washtenaw's off-network link (2616101) for
    hourIDs 13–15 of weekdays, and a road link's row that must not count."""
    link = 26161 * 100 + 1
    hours = pd.DataFrame(
        [(h * 10 + 5, 8, 2020, age, link, 21, source_hours * (age + 1)) for h in (13, 14, 15)
         for age in range(5)] + [(145, 8, 2020, 0, 26161 * 100 + 4, 21, 999.0)],
        columns=["hourDayID", "monthID", "yearID", "ageID", "linkID", "sourceTypeID",
                 "sourceHours"])
    omd = pd.DataFrame([(21, h * 10 + 5, link, 112, 151, 0.25 + 0.1 * (h - 13))
                        for h in (13, 14, 15)] + [(21, 145, link, 112, 300, 0.5)],
                       columns=["sourceTypeID", "hourDayID", "linkID", "polProcessID",
                                "opModeID", "opModeFraction"])
    return {"SourceHours": hours, "OpModeDistribution": omd}


def test_a_databases_own_source_hours_and_op_modes_are_movess_factors(tmp_path):
    import warnings

    from .test_moves_database import scenario_text, washtenaw_tables, write_folder

    write_folder(tmp_path / "cdb", {**washtenaw_tables(), **_activity_tables()})
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb", '[activity]\nsource = "moves-sample"\n'
                                         'first_day = "friday"\n'))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = fleetsim.load_scenario(path)
        r = fleetsim.run(s, tmp_path / "run", figures=False)
    assert dict(s.moves_inputs)["SourceHours"] == "folder cdb"
    assert dict(s.moves_inputs)["OpModeDistribution"] == "folder cdb"
    out = r.moves_output
    mine = out[(out.method == "aggregate-published") & (out.dayID == 5)]
    for r_ in mine.itertuples():
        age = 2020 - r_.modelYearID
        if r_.hourID in (13, 14, 15):  # the database's own, on its off-network link only
            assert r_.sourceHours == 12.5 * (age + 1)
            assert r_.opModeFraction == pytest.approx(0.25 + 0.1 * (r_.hourID - 13), abs=1e-15)
        else:  # an hour the database does not have: no source hours, nothing vented
            assert r_.sourceHours == 0 and r_.emissionQuant == 0
            assert r_.opModeFraction == 0
    hot = mine[mine.hourID == 14]
    np.testing.assert_allclose(hot.emissionQuant, hot.sourceBinActivityFraction * hot.hourlyTVV
                               * hot.sourceHours * hot.opModeFraction, rtol=1e-12)
    assert hot.emissionQuant.sum() > 0
    # The weekend's hours are not in the database: none.
    assert (out[(out.method == "aggregate-published") & (out.dayID == 2)].sourceHours == 0).all()


def test_a_negative_source_hours_row_is_one_keyed_line(tmp_path, capsys):
    from .test_moves_database import refused_folder, washtenaw_tables

    err = refused_folder(tmp_path, capsys, {**washtenaw_tables(), **_activity_tables(-1.0)})
    assert "moves.database: SourceHours (row 0): linkID 2616101, " \
        "sourceTypeID 21: sourceHours must be a number >= 0, got -1.0" in err, err


def test_a_timeline_of_partial_days_and_drives_gives_movess_hours(tmp_path):
    """Park steps laid out by their day and MOVES hourID: a drive's hours and the last day's
    missing hours have no park step, and a dayID's hour is the mean over the days that have it."""
    text = textwrap.dedent("""
        [scenario]
        name = "events"
        [environment]
        moves_zone = { state = "AZ", month = 7 }
        [fuel]
        rvp_psi = 9.0
        [[events]]
        type = "park"
        hours = 30
        [[events]]
        type = "drive"
        hours = 2
        purge_fraction = 0.5
        [[events]]
        type = "park"
        hours = 20
        [[groups]]
        name = "cars"
        moves_fleet = { source_type = 21, year = 2020 }
        vehicles = 200
        population = 1000
        """)
    r = fleetsim.run(parse_scenario(text), tmp_path / "r", figures=False)
    hourly = r.fleet_hourly
    out = r.moves_output
    assert set(out.dayID) == {5}  # Monday to Wednesday: weekdays
    mine = out[(out.method == "per-vehicle") & (out.modelYearID == 2015)]
    h = hourly[(hourly.method == "per-vehicle") & (hourly.group == "cars/MY2015")]
    pop = r.inventory
    pop = pop[(pop.group == "cars/MY2015") & (pop.method == "per-vehicle") & (pop.day == 1)]
    population = pop.population.sum()
    for hour_id in (1, 7, 8, 14):  # 7, 8: the drive's on day 2; 14: not on day 3
        rows = h[h.moves_hour_id == hour_id]
        want = rows.tvv_g.mean() * population * 5 if len(rows) else 0.0
        got = mine[mine.hourID == hour_id].emissionQuant.sum()
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12), hour_id


def test_export_database_writes_whichever_moves_table_the_database_has(
        db, tmp_path, capsys):  # noqa: F811
    """`--database URL` of a MOVES output database fills its MOVESOutput; of a database with both
    tables, both in one transaction: refused as a whole when one is refused."""
    pytest.importorskip("pymysql")
    import warnings

    from .test_mariadb import DDL

    text = washtenaw(300, 1, days=1, population=POPULATION).replace("fits = false",
                                                                    "fits = true")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = fleetsim.run(parse_scenario(text), tmp_path / "r", figures=False)
    assert (run.path / "cumtvvcoeffs_moves.csv").is_file()

    db.sql("DROP DATABASE IF EXISTS outdb; CREATE DATABASE outdb;")
    db.sql(moves_output_ddl(), "outdb")
    url = f"mariadb+pymysql://root@localhost/outdb?unix_socket={db.socket}"
    assert main(["export", str(run.path), "--database", url]) == 0
    mine = run.moves_output[run.moves_output.method == "per-vehicle"]
    assert f"wrote {len(mine)} per-vehicle rows into MOVESOutput" in capsys.readouterr().out
    assert db.sql("SELECT COUNT(*) FROM MOVESOutput", "outdb") == [[str(len(mine))]]
    # Both tables: cumTVVCoeffs fresh, MOVESOutput holding run 1 already. Without --force the
    # MOVESOutput rows are refused, and cumTVVCoeffs is left empty too (one transaction).
    db.sql(DDL, "outdb")
    assert main(["export", str(run.path), "--database", url]) == 2
    assert "already holds" in capsys.readouterr().err
    assert db.sql("SELECT COUNT(*) FROM cumTVVCoeffs", "outdb") == [["0"]]
    assert main(["export", str(run.path), "--database", url, "--moves-run-id", "7"]) == 0
    out = capsys.readouterr().out
    coeffs = pd.read_csv(run.path / "cumtvvcoeffs_moves.csv")
    assert f"wrote {len(coeffs)} rows into cumTVVCoeffs" in out and "MOVESRunID 7" in out
    assert db.sql("SELECT COUNT(*) FROM cumTVVCoeffs", "outdb") == [[str(len(coeffs))]]
