"""A modeller's own MOVES county database as the scenario's source (``[moves] database``): a
folder of CSV tables, and the same tables on a real MariaDB server.

The county database written here is Washtenaw County, MI (countyID 26161, zone 261610) for
August 2020, with values chosen so that each rule shows: MOVES' bundled August temperatures
+ 1 °F, a barometric pressure of 29.095 inHg, an age distribution of five equal model years,
a population of 123,456 cars and two gasoline formulations (RVP 9.0 E10 at 70 %, RVP 7.0 E0 at
30 %: the supply's RVP is 0.7·9 + 0.3·7 = 8.4 psi, its ethanol 0.7·10 = 7 %).
"""

from __future__ import annotations

import dataclasses
import json
import textwrap

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.cli import main
from fleetsim.scenario import load_scenario

from .conftest import MOVES_DIR, SCENARIOS
from .test_mariadb import db  # noqa: F401 - the throwaway MariaDB server

TEMPERATURE_SHIFT_F = 1.0


def washtenaw_tables() -> dict[str, pd.DataFrame]:
    hours = pd.read_csv(MOVES_DIR / "zonemonthhour.csv")
    hours = hours[(hours.zoneID == 261610) & (hours.monthID == 8)].copy()
    hours["temperature"] += TEMPERATURE_SHIFT_F
    return {
        "ZoneMonthHour": hours,
        "County": pd.DataFrame({"countyID": [26161], "stateID": [26],
                                "countyName": ["Washtenaw"], "altitude": ["L"],
                                "GPAFract": [0.0], "barometricPressure": [29.095],
                                "barometricPressureCV": [0.0]}),
        "Zone": pd.DataFrame({"zoneID": [261610], "countyID": [26161],
                              "startAllocFactor": [1.0], "idleAllocFactor": [1.0],
                              "SHPAllocFactor": [1.0]}),
        "SourceTypeAgeDistribution": pd.DataFrame({"sourceTypeID": [21] * 5,
                                                   "yearID": [2020] * 5,
                                                   "ageID": [0, 1, 2, 3, 4],
                                                   "ageFraction": [0.2] * 5}),
        "SourceTypeYear": pd.DataFrame({"yearID": [2020], "sourceTypeID": [21],
                                        "salesGrowthFactor": [1.0],
                                        "sourceTypePopulation": [123456.0],
                                        "migrationRate": [1.0]}),
        "FuelSupply": pd.DataFrame({"fuelRegionID": [100000000, 100000000],
                                    "fuelYearID": [2020, 2020], "monthGroupID": [8, 8],
                                    "fuelFormulationID": [1, 2], "marketShare": [0.7, 0.3],
                                    "marketShareCV": [0.0, 0.0]}),
        "FuelFormulation": pd.DataFrame({"fuelFormulationID": [1, 2], "fuelSubtypeID": [12, 10],
                                         "RVP": [9.0, 7.0], "sulfurLevel": [10.0, 10.0],
                                         "ETOHVolume": [10.0, 0.0]}),
        "RegionCounty": pd.DataFrame({"regionID": [100000000], "countyID": [26161],
                                      "regionCodeID": [1], "fuelYearID": [2020]}),
    }


def write_folder(folder, tables, lower=("SourceTypeAgeDistribution",)):
    folder.mkdir(parents=True, exist_ok=True)
    for name, frame in tables.items():
        # Case does not matter: some files lower-case, as MOVES' CDM writes them.
        frame.to_csv(folder / f"{name.lower() if name in lower else name}.csv", index=False)
    return folder


def refused_folder(tmp_path, capsys, tables) -> str:
    """`fleetsim validate` of the county-database scenario on a CSV folder of ``tables``: it
    exits 2 with one line, returned."""
    write_folder(tmp_path / "cdb", tables)
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb"))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def scenario_text(database, extra=""):
    return textwrap.dedent(f"""
        [scenario]
        name = "cdb"
        days = 2
        [moves]
        database = "{database}"
        county = 26161
        year = 2020
        month = 8
        [aggregate]
        convention = "moves"
        [[groups]]
        name = "cars"
        moves_fleet = {{ source_type = 21 }}
        vehicles = 2000
        """) + extra


def check_washtenaw(s):
    """The scenario holds the database's values, each by MOVES' rule."""
    hours = washtenaw_tables()["ZoneMonthHour"].sort_values("hourID")
    by_hour = hours.temperature.to_numpy()
    # MOVES' clock: instant 0 is hourID 24, instant k hourID k.
    assert s.environment.ambient_f == (by_hour[-1], *by_hour[:-1])
    rh = hours.relHumidity.to_numpy()
    assert s.environment.relative_humidity_pct == (rh[-1], *rh[:-1])
    assert s.environment.pressure_inhg == 29.095
    assert s.fuel.rvp_psi == pytest.approx(0.7 * 9.0 + 0.3 * 7.0, rel=1e-12)
    assert s.fuel.ethanol_pct == pytest.approx(0.7 * 10.0, rel=1e-12)
    years = sorted(g.moves.model_year for g in s.groups)
    assert years == [2016, 2017, 2018, 2019, 2020]
    assert sum(g.vehicles for g in s.groups) == 2000
    assert sum(g.population for g in s.groups) == pytest.approx(123456.0, rel=1e-12)
    sources = dict(s.moves_inputs)
    for table in ("ZoneMonthHour", "County", "SourceTypeAgeDistribution", "SourceTypeYear",
                  "FuelSupply", "FuelFormulation"):
        assert sources[table] == s.moves_database, table
    assert sources["AVFT"] == "fleetsim's MOVES5 defaults"


def test_a_folder_of_moves_tables_gives_the_scenario_its_county_inputs(tmp_path):
    folder = write_folder(tmp_path / "cdb", washtenaw_tables())
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb"))  # relative to the scenario file
    s = load_scenario(path)
    check_washtenaw(s)
    # Labelled as the scenario names it (relative to its folder): the same on every machine.
    assert folder.is_dir() and s.moves_database == "folder cdb"


def test_the_run_and_validate_say_where_each_input_came_from(tmp_path, capsys):
    write_folder(tmp_path / "cdb", washtenaw_tables())
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb"))
    assert main(["validate", str(path)]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "MOVES inputs:" in out and "ZoneMonthHour" in out and "AVFT from fleetsim's" in out
    result = fleetsim.run(load_scenario(path), tmp_path / "run", figures=False)
    manifest = json.loads((result.path / "manifest.json").read_text())
    assert manifest["moves_inputs"]["FuelSupply"] == "folder cdb"
    assert manifest["moves_inputs"]["AVFT"] == "fleetsim's MOVES5 defaults"
    from fleetsim.summary_text import summary_text

    text = " ".join(summary_text(result.path).split())
    assert "MOVES inputs: AVFT from fleetsim's MOVES5 defaults;" in text
    # A known population: the inventory is written, kg per day of the whole county's cars.
    totals = pd.read_parquet(result.path / "totals.parquet")
    assert totals.population.max() == pytest.approx(123456.0)


def test_what_the_database_lacks_comes_from_moves_defaults_or_the_scenario(tmp_path):
    tables = washtenaw_tables()
    for name in ("SourceTypeAgeDistribution", "SourceTypeYear", "FuelSupply",
                 "FuelFormulation", "RegionCounty"):
        tables.pop(name)
    write_folder(tmp_path / "cdb", tables)
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb", "[fuel]\nrvp_psi = 9.0\nethanol_pct = 10.0\n"))
    s = load_scenario(path)
    dist = pd.read_csv(MOVES_DIR / "sourcetypeagedistribution.csv")
    default_ages = dist[(dist.sourceTypeID == 21) & (dist.yearID == 2020)
                        & (dist.ageFraction > 0)]
    assert len(s.groups) == len(default_ages)  # 2,000 cars over MOVES' 41 model years
    assert (s.fuel.rvp_psi, s.fuel.ethanol_pct) == (9.0, 10.0)
    assert all(g.population is None for g in s.groups)
    sources = dict(s.moves_inputs)
    assert sources["SourceTypeAgeDistribution"] == "fleetsim's MOVES5 defaults"
    assert sources["FuelSupply"] == "the scenario's [fuel]"
    assert sources["ZoneMonthHour"] == "folder cdb"


def test_the_scenario_overrides_the_database(tmp_path):
    write_folder(tmp_path / "cdb", washtenaw_tables())
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb", "[fuel]\nrvp_psi = 10.0\n[environment]\n"
                                         "diurnal = { min_f = 72.0, max_f = 96.0 }\n"
                                         "pressure_inhg = 29.5\n"))
    s = load_scenario(path)
    assert (s.fuel.rvp_psi, s.fuel.ethanol_pct, s.environment.pressure_inhg) == (10.0, 0.0, 29.5)
    assert min(s.environment.ambient_f) == 72.0
    sources = dict(s.moves_inputs)
    assert sources["ZoneMonthHour"] == "the scenario's [environment]"
    assert sources["FuelSupply"] == "the scenario's [fuel]"


def test_the_environments_other_keys_stand_beside_the_databases_zone(tmp_path):
    """With the zone's temperatures from the database, [environment] still takes its tank
    temperature model (it is read as with any other source of temperatures)."""
    write_folder(tmp_path / "cdb", washtenaw_tables())
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb", '[environment]\ntank_temperature = "moves-cold-soak"\n'))
    s = load_scenario(path)
    assert s.environment.tank_temperature == "moves-cold-soak"
    assert dict(s.moves_inputs)["ZoneMonthHour"] == "folder cdb"
    assert s.environment.pressure_inhg == 29.095


def _drop_row(table, **where):
    def change(tables):
        t = tables[table]
        mask = np.ones(len(t), dtype=bool)
        for k, v in where.items():
            mask &= t[k].to_numpy() == v
        tables[table] = t[~mask]
    return change


def _set(table, column, value):
    def change(tables):
        tables[table] = tables[table].assign(**{column: value})
    return change


@pytest.mark.parametrize("change, start", [
    (_drop_row("County", countyID=26161),
     "moves.county: 26161 is not in the database's County table"),
    (_set("ZoneMonthHour", "monthID", 7),
     "moves.month: ZoneMonthHour has no temperatures for zoneID 261610 (county 26161), "
     "monthID 8"),
    (_drop_row("ZoneMonthHour", hourID=15),
     "moves.database: ZoneMonthHour: zoneID 261610, monthID 8: no hourID 15"),
    (_set("SourceTypeAgeDistribution", "ageFraction", 0.19),
     "moves.database: SourceTypeAgeDistribution: sourceTypeID 21, yearID 2020: ageFraction "
     "sums to 0.95, not 1"),
    (_set("FuelSupply", "marketShare", 0.45),
     "moves.database: FuelSupply: fuelRegionID 100000000, fuelYearID 2020, monthGroupID 8: the "
     "gasoline formulations' marketShare sums to 0.9, not 1"),
    (_set("ZoneMonthHour", "temperature", 400.0),
     "moves.database: ZoneMonthHour (row 2): zoneID 261610, monthID 8, hourID"),
    (lambda t: t.update(County=t["County"].drop(columns="barometricPressure")),
     "moves.database: County (County.csv): missing column 'barometricPressure'"),
])
def test_a_bad_county_database_is_one_keyed_line(tmp_path, capsys, change, start):
    tables = washtenaw_tables()
    change(tables)
    err = refused_folder(tmp_path, capsys, tables)
    assert err.startswith(f"fleetsim: error: {start}"), err


def test_a_database_that_is_not_there_is_one_keyed_line(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("no-such-folder"))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fleetsim: error: moves.database: 'no-such-folder' is not a folder")
    path.write_text(scenario_text("no-such-folder").replace("county = 26161\n", ""))
    assert main(["validate", str(path)]) == 2
    assert capsys.readouterr().err.startswith("fleetsim: error: moves.county: required")


# --- the same county database on a MariaDB server ---------------------------------------


@pytest.fixture(scope="module")
def server_url(db):  # noqa: F811 - the fixture imported above
    pytest.importorskip("sqlalchemy")
    pytest.importorskip("pymysql")
    import sqlalchemy

    db.sql("CREATE DATABASE washtenaw_cdb; CREATE USER 'modeller'@'localhost' IDENTIFIED BY "
           "'s3cret-pw'; GRANT SELECT ON washtenaw_cdb.* TO 'modeller'@'localhost';")
    root = f"mariadb+pymysql://root@localhost/washtenaw_cdb?unix_socket={db.socket}"
    engine = sqlalchemy.create_engine(root)
    with engine.begin() as connection:
        for name, frame in washtenaw_tables().items():
            # MOVES' MariaDB lower-cases table names (lower_case_table_names=1).
            frame.to_sql(name.lower(), connection, index=False)
    engine.dispose()
    return f"mariadb+pymysql://modeller:s3cret-pw@localhost/washtenaw_cdb?unix_socket={db.socket}"


def test_a_county_database_on_mariadb_gives_the_same_inputs_as_its_csv_files(
        tmp_path, server_url):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(server_url))
    s = load_scenario(path)
    check_washtenaw(s)
    assert s.moves_database.startswith("database mariadb+pymysql://modeller:***@localhost/")
    write_folder(tmp_path / "cdb", washtenaw_tables())
    path.write_text(scenario_text("cdb"))
    from_csv = load_scenario(path)
    assert s.groups == from_csv.groups and s.fuel == from_csv.fuel
    assert s.environment == dataclasses.replace(from_csv.environment,
                                                moves_zone=s.environment.moves_zone)


def test_the_password_comes_from_the_environment_and_is_never_printed(
        tmp_path, capsys, monkeypatch, server_url):
    path = tmp_path / "s.toml"
    without = server_url.replace(":s3cret-pw@", "@")
    path.write_text(scenario_text(without))
    monkeypatch.setenv("FLEETSIM_MOVES_DB_PASSWORD", "s3cret-pw")
    assert main(["validate", str(path)]) == 0
    assert "s3cret" not in capsys.readouterr().out
    monkeypatch.setenv("FLEETSIM_MOVES_DB_PASSWORD", "wrong-pw")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the server refused the credentials" in err, err
    assert "wrong-pw" not in err and "s3cret" not in err
    path.write_text(scenario_text(server_url.replace("s3cret-pw", "typo-pw")))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "refused the credentials" in err and "typo-pw" not in err, err


def test_a_server_that_does_not_answer_is_one_keyed_line(tmp_path, capsys, server_url):
    path = tmp_path / "s.toml"
    gone = server_url.split("?unix_socket=")[0] + f"?unix_socket={tmp_path / 'no-socket'}"
    path.write_text(scenario_text(gone))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fleetsim: error: moves.database: "), err
    assert "the server did not answer" in err and "s3cret" not in err


# --- the run's cumTVVCoeffs rows written back into a MOVES input database -------------------


@pytest.fixture(scope="module")
def moves_run(tmp_path_factory):
    from fleetsim.scenario import parse_scenario

    from .test_moves_fleet import fleet_text

    folder = tmp_path_factory.mktemp("export")
    s = parse_scenario(fleet_text(n=1500, days=2, env='moves_zone = { state = "AZ", month = 7 }'))
    return fleetsim.run(s, folder / "run", figures=False)


@pytest.fixture()
def input_db(db):  # noqa: F811
    from .test_mariadb import DDL

    db.sql("DROP DATABASE IF EXISTS export_input; CREATE DATABASE export_input;")
    db.sql(DDL, "export_input")
    return f"mariadb+pymysql://root@localhost/export_input?unix_socket={db.socket}"


def test_export_writes_the_runs_rows_into_moves_cumtvvcoeffs_and_replaces_only_with_force(
        moves_run, input_db, db, capsys):  # noqa: F811
    pytest.importorskip("pymysql")
    from fleetsim.io.moves_export import MOVES_FILE_NAME

    table = pd.read_csv(moves_run.path / MOVES_FILE_NAME)
    assert main(["export", str(moves_run.path), "--database", input_db]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {len(table)} rows into cumTVVCoeffs of ")
    rows = db.sql("SELECT regClassID, modelYearGroupID, ageGroupID, tvvEquation, leakFraction "
                  "FROM cumTVVCoeffs ORDER BY regClassID, modelYearGroupID, ageGroupID",
                  "export_input")
    want = table.sort_values(["regClassID", "modelYearGroupID", "ageGroupID"])
    assert [r[3] for r in rows] == list(want.tvvEquation)
    assert [float(r[4]) for r in rows] == pytest.approx(list(want.leakFraction), rel=1e-12)
    # Again: every key is there, so nothing is replaced without --force, and the table is
    # as the first export left it.
    assert main(["export", str(moves_run.path), "--database", input_db]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"already holds {len(table)} of the run's {len(table)} keys" \
        in err and "--force replaces them" in err, err
    assert db.sql("SELECT COUNT(*) FROM cumTVVCoeffs", "export_input") == [[str(len(table))]]
    db.sql("UPDATE cumTVVCoeffs SET tvvEquation = 'stale'", "export_input")
    assert main(["export", str(moves_run.path), "--database", input_db, "--force"]) == 0
    assert f"{len(table)} of them replaced" in capsys.readouterr().out
    assert db.sql("SELECT COUNT(*) FROM cumTVVCoeffs WHERE tvvEquation = 'stale'",
                  "export_input") == [["0"]]
    assert db.sql("SELECT COUNT(*) FROM cumTVVCoeffs", "export_input") == [[str(len(table))]]


def test_export_creates_no_table_and_refuses_a_table_of_other_columns(
        moves_run, input_db, db, capsys):  # noqa: F811
    pytest.importorskip("pymysql")
    db.sql("DROP TABLE cumTVVCoeffs", "export_input")
    assert main(["export", str(moves_run.path), "--database", input_db]) == 2
    err = capsys.readouterr().err
    assert "has no cumTVVCoeffs table; fleetsim creates none" in err, err
    assert db.sql("SHOW TABLES", "export_input") == []
    db.sql("CREATE TABLE cumTVVCoeffs (regClassID smallint, modelYearGroupID int, "
           "ageGroupID smallint, polProcessID int, tvvTermA float)", "export_input")
    assert main(["export", str(moves_run.path), "--database", input_db]) == 2
    err = capsys.readouterr().err
    assert "cumTVVCoeffs: column 6 is None, MOVES' schema has 'tvvTermB'" in err, err
    assert db.sql("SELECT COUNT(*) FROM cumTVVCoeffs", "export_input") == [["0"]]


def test_export_of_a_run_without_moves_fleets_is_one_keyed_line(tmp_path, capsys):
    run = fleetsim.run(load_scenario(SCENARIOS / "e77-ideal.toml"), tmp_path / "run", figures=False)
    assert main(["export", str(run.path), "--database", "mariadb+pymysql://u@h/db"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fleetsim: error: RUN_DIR: ") and "has no cumtvvcoeffs_moves.csv" in err


# --- I/M programs: IMCoverage × IMFactor (MOVES' TVV-1) ---------------------------------------


def im_programs() -> pd.DataFrame:
    """Two of the county's I/M programs for cars (one covering 1996–2016 with 93 % compliance,
    one 2001–2020 with 80 %), a diesel row and a program of 2019 that must not count."""
    return pd.DataFrame({
        "polProcessID": [112, 112, 112, 112], "stateID": [26] * 4, "countyID": [26161] * 4,
        "yearID": [2020, 2020, 2020, 2019], "sourceTypeID": [21] * 4, "fuelTypeID": [1, 1, 2, 1],
        "IMProgramID": [1, 2, 3, 4], "begModelYearID": [1996, 2001, 1996, 1996],
        "endModelYearID": [2016, 2020, 2020, 2020], "inspectFreq": [1, 2, 1, 1],
        "testStandardsID": [41, 43, 41, 41], "useIMyn": ["Y", "Y", "Y", "Y"],
        "complianceFactor": [93.0, 80.0, 90.0, 50.0]})


def _expected_im(model_year: int) -> float:
    """TVV-1 written out: Σ IMFactor × complianceFactor / 100 over the programs that cover the
    model year, IMFactor from MOVES' default table by its IM model year group and age group."""
    factors = pd.read_csv(MOVES_DIR / "imfactor.csv")
    groups = pd.read_csv(MOVES_DIR / "immodelyeargroups.csv").set_index("modelYearID")
    age = 2020 - model_year
    age_group = 3 if age <= 3 else 405 if age <= 5 else 607  # this county's ages are 0..4
    total = 0.0
    for p in im_programs().itertuples():
        if p.yearID != 2020 or p.fuelTypeID != 1 or not (
                p.begModelYearID <= model_year <= p.endModelYearID):
            continue
        row = factors[(factors.inspectFreq == p.inspectFreq)
                      & (factors.testStandardsID == p.testStandardsID)
                      & (factors.sourceTypeID == 21) & (factors.fuelTypeID == 1)
                      & (factors.IMModelYearGroupID == groups.IMModelYearGroupID[model_year])
                      & (factors.ageGroupID == age_group)]
        total += float(row.IMFactor.iloc[0]) * p.complianceFactor / 100.0
    return total


def _check_im(s):
    coeffs = pd.read_csv(MOVES_DIR / "cumtvvcoeffs.csv")
    for g in s.groups:
        want = _expected_im(g.moves.model_year)
        assert g.moves.im_coverage == pytest.approx(want, rel=1e-12), g.name
        row = coeffs[(coeffs.regClassID == 20) & (coeffs.ageGroupID == g.moves.age_group)
                     & (coeffs.modelYearGroupID == g.moves.model_year_group)].iloc[0]
        im = row.leakFractionIM if row.leakFractionIM == row.leakFractionIM else row.leakFraction
        assert g.moves.vehicle_leak_fraction == pytest.approx(
            (1 - want) * row.leakFraction + want * im, rel=1e-12)
    assert {round(g.moves.im_coverage, 6) for g in s.groups} != {0.0}
    sources = dict(s.moves_inputs)
    assert sources["IMCoverage"] == s.moves_database
    assert sources["IMFactor"] == "fleetsim's MOVES5 defaults"


def test_a_countys_im_programs_set_each_model_years_im_coverage(tmp_path):
    tables = {**washtenaw_tables(), "IMCoverage": im_programs()}
    write_folder(tmp_path / "cdb", tables)
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb"))
    s = load_scenario(path)
    _check_im(s)
    # A group's own im_coverage wins over the database's.
    path.write_text(scenario_text("cdb").replace("source_type = 21 }",
                                                 "source_type = 21, im_coverage = 0.25 }"))
    assert {g.moves.im_coverage for g in load_scenario(path).groups} == {0.25}
    # Without IMCoverage there is no I/M program, and validate says so.
    path.write_text(scenario_text("cdb2"))
    write_folder(tmp_path / "cdb2", washtenaw_tables())
    plain = load_scenario(path)
    assert {g.moves.im_coverage for g in plain.groups} == {0.0}
    assert dict(plain.moves_inputs)["IMCoverage"] == ("nowhere (the database has no IMCoverage: "
                                                      "no I/M program)")


@pytest.mark.parametrize("column, value, message", [
    ("complianceFactor", 120.0, "complianceFactor must be a percentage in 0..100, got 120.0"),
    ("begModelYearID", 2030, "begModelYearID must be a model year <= endModelYearID"),
    ("useIMyn", "maybe", "useIMyn must be Y or N, got 'maybe'"),
])
def test_a_bad_im_program_is_one_keyed_line(tmp_path, capsys, column, value, message):
    programs = im_programs()
    programs.loc[0, column] = value
    err = refused_folder(tmp_path, capsys, {**washtenaw_tables(), "IMCoverage": programs})
    assert err.startswith(
        "fleetsim: error: moves.database: IMCoverage (row 2): sourceTypeID 21, begModelYearID ")
    assert message in err, err


def on_server_and_in_a_folder(db, tmp_path, name: str, tables: dict):  # noqa: F811
    """The scenario of ``tables`` as a database ``name`` on the test's MariaDB server and as a
    CSV folder: (from the server, from the folder)."""
    pytest.importorskip("sqlalchemy")
    pytest.importorskip("pymysql")
    import sqlalchemy

    db.sql(f"CREATE DATABASE {name};")
    url = f"mariadb+pymysql://root@localhost/{name}?unix_socket={db.socket}"
    engine = sqlalchemy.create_engine(url)
    with engine.begin() as connection:
        for table, frame in tables.items():
            frame.to_sql(table.lower(), connection, index=False)
    engine.dispose()
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(url))
    on_server = load_scenario(path)
    write_folder(tmp_path / "cdb", tables)
    path.write_text(scenario_text("cdb"))
    return on_server, load_scenario(path)


def test_im_programs_on_mariadb_are_the_csv_folders(tmp_path, db):  # noqa: F811
    on_server, from_csv = on_server_and_in_a_folder(
        db, tmp_path, "im_cdb", {**washtenaw_tables(), "IMCoverage": im_programs()})
    _check_im(on_server)
    assert on_server.groups == from_csv.groups


# --- the database's own cumTVVCoeffs ---------------------------------------------------------


def own_coeffs() -> pd.DataFrame:
    """MOVES' default cumTVVCoeffs with passenger cars' (regClass 20) canisters doubled."""
    coeffs = pd.read_csv(MOVES_DIR / "cumtvvcoeffs.csv")
    coeffs.loc[coeffs.regClassID == 20, "averageCanisterCapacity"] *= 2
    return coeffs


def test_a_databases_own_cumtvvcoeffs_replaces_moves_defaults(tmp_path):
    default = pd.read_csv(MOVES_DIR / "cumtvvcoeffs.csv")
    write_folder(tmp_path / "cdb", {**washtenaw_tables(), "cumTVVCoeffs": own_coeffs()})
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("cdb"))
    s = load_scenario(path)
    assert dict(s.moves_inputs)["cumTVVCoeffs"] == s.moves_database
    for g in s.groups:
        row = default[(default.regClassID == 20) & (default.ageGroupID == g.moves.age_group)
                      & (default.modelYearGroupID == g.moves.model_year_group)].iloc[0]
        assert dict(g.attributes)["canister_g"] == 2 * row.averageCanisterCapacity
        assert g.moves.value("averageCanisterCapacity") == 2 * row.averageCanisterCapacity
        assert g.moves.value("tankSize") == row.tankSize  # the rest as the database has it
    write_folder(tmp_path / "plain", washtenaw_tables())
    path.write_text(scenario_text("plain"))
    assert "cumTVVCoeffs" not in dict(load_scenario(path).moves_inputs)  # MOVES' shipped


@pytest.mark.parametrize("column, value, message", [
    ("tvvEquation", "0.5*Xn", "tvvEquation '0.5*Xn' is not one of MOVES' labels fleetsim "
                              "evaluates (T0, T1,"),
    ("leakFraction", 1.5, "leakFraction must be 0..1, got 1.5"),
    ("averageCanisterCapacity", -3.0, "averageCanisterCapacity must be >= 0, got -3.0"),
])
def test_a_bad_cumtvvcoeffs_row_is_one_keyed_line(tmp_path, capsys, column, value, message):
    coeffs = own_coeffs()
    coeffs[column] = coeffs[column].astype(object)
    coeffs.loc[0, column] = value
    err = refused_folder(tmp_path, capsys, {**washtenaw_tables(), "cumTVVCoeffs": coeffs})
    assert err.startswith(
        "fleetsim: error: moves.database: cumTVVCoeffs (row 2): regClassID 10, "
        "modelYearGroupID 1996, ageGroupID 3: "), err
    assert message in err, err


def test_a_databases_cumtvvcoeffs_on_mariadb_is_the_csv_folders(tmp_path, db):  # noqa: F811
    on_server, from_csv = on_server_and_in_a_folder(
        db, tmp_path, "coeffs_cdb", {**washtenaw_tables(), "cumTVVCoeffs": own_coeffs()})
    assert on_server.groups == from_csv.groups
    assert {dict(g.attributes)["canister_g"] for g in on_server.groups} == {275.0}
