"""The MOVES export in a real MariaDB, run through MOVES' own steps (issue 21).

A throwaway server in a temporary folder; cumTVVCoeffs created with MOVES' schema
(shared/moves/README.md, "cumTVVCoeffs as MOVES' input database declares it"); the export loaded
with the documented statement; every ``tvvEquation`` evaluated in SQL at X = 0…500 g in the
column ``Xn`` and every ``leakEquation`` in the column ``TVGdaily``, as MOVES' calculator
pastes them, and MOVES' vented mass ``greatest(0, (1 − leakFraction)·tvv + leakFraction·leak)``
compared with the fits in Python.

Where MariaDB is not installed the tests skip with the reason, unless
``FLEETSIM_REQUIRE_MARIADB=1`` (``.ci/run`` sets it, and installs Debian's mariadb-server): then
a missing server fails them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

import fleetsim
from fleetsim.io.moves_export import MOVES_COLUMNS, MOVES_FILE_NAME, read_moves_csv
from fleetsim.scenario import parse_scenario

from .test_moves_fleet import fleet_text

SERVER = shutil.which("mariadbd") or shutil.which("mariadbd", path="/usr/sbin:/usr/local/sbin")
CLIENT = shutil.which("mariadb")
INSTALL = shutil.which("mariadb-install-db")
REQUIRED = os.environ.get("FLEETSIM_REQUIRE_MARIADB") == "1"

#: MOVES' cumTVVCoeffs, as its input database declares it (shared/moves/README.md).
DDL = """
CREATE TABLE cumTVVCoeffs (
  regClassID smallint(6) NOT NULL, modelYearGroupID int(11) NOT NULL,
  ageGroupID smallint(6) NOT NULL, polProcessID int NOT NULL,
  tvvTermA float NULL, tvvTermB float NULL, tvvTermC float NULL, tvvTermACV float NULL,
  tvvTermBCV float NULL, tvvTermCCV float NULL, tvvTermAIM float NULL, tvvTermBIM float NULL,
  tvvTermCIM float NULL, tvvTermAIMCV float NULL, tvvTermBIMCV float NULL,
  tvvTermCIMCV float NULL, backPurgeFactor double, averageCanisterCapacity double,
  tvvEquation varchar(4096) NOT NULL DEFAULT '', leakEquation varchar(4096) NOT NULL DEFAULT '',
  leakFraction double, tankSize double, tankFillFraction double, leakFractionIM double,
  PRIMARY KEY (regClassID, modelYearGroupID, ageGroupID, polProcessID)
) ENGINE=MyISAM DEFAULT CHARSET=utf8mb4;
"""
X_VALUES = np.arange(0.0, 501.0, 5.0)
TVG_DAILY = np.array([0.0, 3.5, 12.0, 40.0, 95.5])


class MariaDB:
    """A server of its own in a temporary folder, reached through its socket only."""

    def __init__(self):
        self.dir = Path(tempfile.mkdtemp(prefix="fleetsim-mariadb-"))
        self.socket = self.dir / "sock"
        subprocess.run([INSTALL, "--no-defaults", f"--datadir={self.dir / 'data'}",
                        "--user=root", "--auth-root-authentication-method=normal",
                        "--skip-test-db"], check=True, capture_output=True)
        self.proc = subprocess.Popen(
            [SERVER, "--no-defaults", f"--datadir={self.dir / 'data'}",
             f"--socket={self.socket}", "--skip-networking", "--user=root",
             f"--pid-file={self.dir / 'pid'}", f"--log-error={self.dir / 'err.log'}",
             "--local-infile=1", "--lower-case-table-names=1"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"mariadbd exited: {(self.dir / 'err.log').read_text()}")
            if self.socket.exists() and self._try("SELECT 1"):
                break
            time.sleep(0.2)
        else:
            raise RuntimeError("mariadbd did not start in 60 s")
        self.sql("CREATE DATABASE movesinput")

    def _try(self, text: str) -> bool:
        return self._client(text, check=False).returncode == 0

    def _client(self, text: str, database: str | None = None, check: bool = True):
        args = [CLIENT, "--no-defaults", f"--socket={self.socket}", "-uroot", "--batch",
                "--raw", "--skip-column-names", "--local-infile=1"]
        if database:
            args.append(database)
        return subprocess.run(args, input=text, text=True, capture_output=True, check=check)

    def sql(self, text: str, database: str | None = None) -> list[list[str]]:
        done = self._client(text, database, check=False)
        if done.returncode:
            raise RuntimeError(f"mariadb: {done.stderr.strip()[-1500:]}")
        out = done.stdout
        return [line.split("\t") for line in out.splitlines() if line]

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.fixture(scope="module")
def db():
    if not (SERVER and CLIENT and INSTALL):
        if REQUIRED:
            pytest.fail("FLEETSIM_REQUIRE_MARIADB=1 but mariadbd / mariadb / "
                        "mariadb-install-db are not installed")
        pytest.skip("MariaDB is not installed (Debian: apt-get install mariadb-server); "
                    ".ci/run installs it and sets FLEETSIM_REQUIRE_MARIADB=1")
    server = MariaDB()
    yield server
    server.close()


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    """A MOVES default fleet of every model year (pooled and single-year groups, leakers)."""
    folder = tmp_path_factory.mktemp("maria")
    s = parse_scenario(fleet_text(n=4000, days=2, env='moves_zone = { state = "AZ", month = 7 }'))
    return fleetsim.run(s, folder / "run", figures=False)


def test_the_export_loads_into_moves_cumtvvcoeffs_without_a_warning(db, export):
    path = export.path / MOVES_FILE_NAME
    assert b"\r" not in path.read_bytes()  # LF line ends
    rows = db.sql(DDL + f"""
        LOAD DATA LOCAL INFILE '{path}' REPLACE INTO TABLE cumTVVCoeffs
          FIELDS TERMINATED BY ',' OPTIONALLY ENCLOSED BY '"' IGNORE 1 LINES;
        SHOW WARNINGS;
        SELECT COUNT(*) FROM cumTVVCoeffs;""", "movesinput")
    table = read_moves_csv(path)
    assert rows == [[str(len(table))]], rows  # no warning row before the count
    columns = db.sql("SELECT column_name FROM information_schema.columns WHERE "
                     "table_name = 'cumtvvcoeffs' ORDER BY ordinal_position")
    assert tuple(c[0] for c in columns) == MOVES_COLUMNS


def test_every_equation_runs_in_movess_sql_and_gives_the_fits(db, export):
    table = read_moves_csv(export.path / MOVES_FILE_NAME)
    values = ",".join(f"({float(x)!r})" for x in X_VALUES)
    tvg = ",".join(f"({float(t)!r})" for t in TVG_DAILY)
    # MOVES' calculator pastes each distinct expression into a case over the row's label.
    tvv_case = " ".join(f"WHEN c.tvvEquation = '{e}' THEN {e}"
                        for e in sorted(set(table.tvvEquation)))
    leak_case = " ".join(f"WHEN c.leakEquation = '{e}' THEN {e}"
                         for e in sorted(set(table.leakEquation)))
    rows = db.sql(f"""
        DROP TABLE IF EXISTS xs, tvgs;
        CREATE TABLE xs (Xn double); INSERT INTO xs VALUES {values};
        CREATE TABLE tvgs (TVGdaily double); INSERT INTO tvgs VALUES {tvg};
        SELECT c.regClassID, c.modelYearGroupID, c.ageGroupID, xs.Xn, tvgs.TVGdaily,
               CASE {tvv_case} END,
               CASE {leak_case} END,
               greatest(0, (1 - c.leakFraction) * (CASE {tvv_case} END)
                           + c.leakFraction * (CASE {leak_case} END))
        FROM cumTVVCoeffs c, xs, tvgs;""", "movesinput")
    assert len(rows) == len(table) * len(X_VALUES) * len(TVG_DAILY)
    by_key = {(int(r.regClassID), int(r.modelYearGroupID), int(r.ageGroupID)): r
              for r in table.itertuples()}
    shares = {g.moves.model_year_group: g.moves.leak_share for g in export.scenario.groups}
    for reg, myg, age, x, t, tvv, leak, vented in rows:
        r = by_key[int(reg), int(myg), int(age)]
        x, t = float(x), float(t)
        want_tvv = float(r.curve(x))
        want_leak = shares[int(myg)] * t
        assert float(tvv) == pytest.approx(want_tvv, rel=1e-9, abs=1e-9)
        assert float(leak) == pytest.approx(want_leak, rel=1e-12, abs=1e-12)
        want = max(0.0, (1 - r.leakFraction) * want_tvv + r.leakFraction * want_leak)
        assert float(vented) == pytest.approx(want, rel=1e-9, abs=1e-9)


def test_the_exported_curves_are_the_runs_own_fits(export):
    table = read_moves_csv(export.path / MOVES_FILE_NAME)
    fits = export.fits
    exported = fits[fits.exported]
    assert set(exported.model_year_group) == set(table.modelYearGroupID)
    for r in table.itertuples():
        mine = exported[exported.model_year_group == r.modelYearGroupID]
        assert len(mine) == 1
        coeffs = mine[list("ABCDEF")].to_numpy()[0]
        np.testing.assert_allclose(r.curve.coefficients, coeffs, rtol=1e-15)
        assert mine.physical.iloc[0]


def _cold_soak_profiles():
    """Every bundled zone-month's cold-soak tank temperature at hourIDs 1..24 (fleetsim's
    MOVES recurrence on the zone's day, its hourID 1 following hourID 24)."""
    from fleetsim.moves.tables import moves_table
    from fleetsim.physics.tank_temperature import moves_cold_soak

    zmh = moves_table("zonemonthhour.csv").sort_values(["zoneID", "monthID", "hourID"])
    keys, profiles = [], []
    for (zone, month), rows in zmh.groupby(["zoneID", "monthID"], sort=True):
        t = rows.temperature.to_numpy(dtype=float)
        profiles.append(moves_cold_soak(np.append(t, t[0]))[:24])
        keys.append((int(zone), int(month)))
    return keys, np.array(profiles)


def test_the_peak_hour_is_movess_tvv2_in_every_zone_month(db, tmp_path):
    from fleetsim.aggregate.moves import peak_hours

    keys, profiles = _cold_soak_profiles()
    assert len(keys) == 639
    rows = tmp_path / "coldsoak.tsv"
    rows.write_text("".join(f"{z}\t{m}\t{h + 1}\t{float(profiles[i, h])!r}\n"
                            for i, (z, m) in enumerate(keys) for h in range(24)))
    # MOVES' DDL (database/CreateDefault.sql) and TVV-2 verbatim
    # (MultidayTankVaporVentingCalculator.sql), grouped by zone too: MOVES runs one zone at a time.
    got = db.sql(f"""
        CREATE TABLE ColdSoakTankTemperature (
          zoneID int(11) NOT NULL, monthID smallint(6) NOT NULL, hourID smallint(6) NOT NULL,
          coldSoakTankTemperature float NOT NULL, PRIMARY KEY (zoneID, monthID, hourID)
        ) ENGINE=MyISAM;
        LOAD DATA LOCAL INFILE '{rows}' INTO TABLE ColdSoakTankTemperature;
        select zoneID, monthID,
        999-mod(max(round(coldSoakTankTemperature,2)*100000+(999-hourID)),1000) as peakHourID
        from ColdSoakTankTemperature
        group by zoneID, monthID
        order by zoneID, monthID;
        DROP TABLE ColdSoakTankTemperature;""", "movesinput")
    moves = {(int(z), int(m)): int(float(p)) for z, m, p in got}
    assert len(moves) == 639
    ours = peak_hours(profiles) + 1  # hour index -> hourID
    differ = [(k, moves[k], int(p)) for k, p in zip(keys, ours) if moves[k] != p]
    assert differ == []
