"""A run's tables written back into MOVES databases: ``fleetsim export RUN``.

* ``--database URL``: into each MOVES table the database has. A MOVES input database's
  ``cumTVVCoeffs`` takes the run's ``cumtvvcoeffs_moves.csv`` rows (MOVES' cumTVVCoeffs schema,
  its fits as MOVES expressions); a row whose key (regClassID, modelYearGroupID, ageGroupID,
  polProcessID) is there already is replaced only with ``--force``. A MOVES output database's
  ``MOVESOutput`` takes one method's ``moves_output.parquet`` rows (MOVES' TVV-8/9,
  analysis/moves_output.py) as MOVES run ``--moves-run-id`` (default 1): roadTypeID 1
  (off-network, where cold soak is), iterationID 1, the columns fleetsim does not know NULL;
  rows of that MOVESRunID already there are replaced only with ``--force``. A database with
  both tables takes both; one with neither is refused.
* ``--output-database URL``: the MOVESOutput rows alone, into that database's ``MOVESOutput``.

Each on a MariaDB/MySQL server, all of one database in one transaction, every table checked
before any is written (MOVES' tables are MyISAM, which a transaction does not roll back: a
refusal must come first). Nothing is created: a
table must exist with MOVES' columns in MOVES' order (the command refuses, naming the table and
the first column that differs).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fleetsim.errors import FleetsimInputError
from fleetsim.io.folders import not_a_run_folder
from fleetsim.io.moves_export import MOVES_COLUMNS, MOVES_FILE_NAME
from fleetsim.moves.tables import MOVESOUTPUT_COLUMNS

TABLE = "cumTVVCoeffs"
KEY_COLUMNS = ("regClassID", "modelYearGroupID", "ageGroupID", "polProcessID")
OUTPUT_TABLE = "MOVESOutput"
OUTPUT_FILE = "moves_output.parquet"
#: MOVES' roadTypeID of the off-network link, where vehicles cold soak.
OFF_NETWORK = 1
#: Why a run has each file (for the line that says it has not).
WHY = {MOVES_FILE_NAME: "a run with moves_fleet groups writes it",
       OUTPUT_FILE: "a run with moves_fleet groups of a known population writes it"}


@dataclass(frozen=True)
class Options:
    """What ``fleetsim export`` was asked: the method and MOVESRunID of MOVESOutput's rows."""

    force: bool = False
    method: str = "per-vehicle"
    run_id: int = 1


def _run_folder(run_dir) -> Path:
    run_dir = Path(run_dir)
    why = not_a_run_folder(run_dir) if run_dir.is_dir() else "it is not a folder"
    if why:
        raise FleetsimInputError(f"RUN_DIR: {run_dir} is not a fleetsim run folder: {why}")
    return run_dir


def _run_file(run_dir: Path, name: str) -> Path:
    path = run_dir / name
    if not path.is_file():
        raise FleetsimInputError(f"RUN_DIR: {run_dir} has no {name} ({WHY[name]})")
    return path


def _open(url: str, key: str):
    if "://" not in str(url):
        raise FleetsimInputError(f"{key}: a MOVES database's URL, e.g. "
                                 "mariadb+pymysql://user@host:3306/movesinput")
    from fleetsim.moves.database import SqlDatabase

    return SqlDatabase(url, key=key)  # the moves-db extra's one-line error first


def _moves_table(db, key: str, table: str, want: tuple[str, ...]) -> tuple[str, list[str]]:
    """The table's own name and columns, once they are MOVES' in MOVES' order."""
    import sqlalchemy

    actual = db.tables.get(table.lower())
    if actual is None:
        raise FleetsimInputError(f"{key}: {db.safe} has no {table} table; fleetsim creates "
                                 "none: create it with MOVES' schema (docs/conventions.md)")
    columns = [c["name"] for c in sqlalchemy.inspect(db.engine).get_columns(actual)]
    for i, (have, need) in enumerate(zip([*columns, None], [*want, None])):
        if (have or "").lower() != (need or "").lower():
            raise FleetsimInputError(
                f"{key}: {table}: column {i + 1} is {have!r}, MOVES' schema has {need!r} "
                f"({len(want)} columns: {', '.join(want[:4])}, …)")
    return actual, columns


def _insert(connection, actual: str, columns: list[str], names, records) -> None:
    import sqlalchemy

    quoted = ", ".join(f"`{c}`" for c in columns)
    values = ", ".join(f":{c}" for c in names)
    connection.execute(sqlalchemy.text(f"INSERT INTO `{actual}` ({quoted}) VALUES ({values})"),
                       records)


def _plain(v):
    import pandas as pd

    return None if pd.isna(v) else v.item() if hasattr(v, "item") else v


def _coeff_records(path: Path) -> list[dict]:
    import pandas as pd

    rows = pd.read_csv(path, dtype={"tvvEquation": str, "leakEquation": str})
    return [{c: _plain(v) for c, v in zip(MOVES_COLUMNS, row)}
            for row in rows[list(MOVES_COLUMNS)].itertuples(index=False)]


def _write_coeffs(connection, db, key: str, table: tuple, records: list[dict], force: bool):
    """Check cumTVVCoeffs' rows against the table; return the write, which returns its line.

    Every check before any write: MOVES' tables are MyISAM, which no transaction rolls back.
    """
    import sqlalchemy

    actual, columns = table
    where = " AND ".join(f"`{c}` = :{c}" for c in KEY_COLUMNS)
    keys = ", ".join(f"`{c}`" for c in KEY_COLUMNS)
    # The table's keys read once, not one query a row.
    held = {tuple(row) for row in connection.execute(sqlalchemy.text(
        f"SELECT {keys} FROM `{actual}`"))}
    there = [{c: r[c] for c in KEY_COLUMNS} for r in records
             if tuple(r[c] for c in KEY_COLUMNS) in held]
    if there and not force:
        first = ", ".join(f"{c} {there[0][c]}" for c in KEY_COLUMNS)
        raise FleetsimInputError(f"{key}: {TABLE} already holds {len(there)} of the run's "
                                 f"{len(records)} keys (first: {first}); --force replaces them")


    def write() -> str:
        if there:
            connection.execute(sqlalchemy.text(f"DELETE FROM `{actual}` WHERE {where}"), there)
        _insert(connection, actual, columns, MOVES_COLUMNS, records)
        replaced = f", {len(there)} of them replaced" if there else ""
        return f"wrote {len(records)} rows into {TABLE} of {db.safe}{replaced}"
    return write


def output_records(table, method: str, run_id: int) -> list[dict]:
    """MOVESOutput rows of one method of a run's moves_output (module docstring)."""
    mine = table[table.method == method]
    if mine.empty:
        raise FleetsimInputError(f"--method: one of {', '.join(sorted(table.method.unique()))}, "
                                 f"got {method!r}")
    given = {"MOVESRunID": run_id, "iterationID": 1, "roadTypeID": OFF_NETWORK}
    return [{c: (given[c] if c in given else _plain(getattr(row, c)) if hasattr(row, c)
                 else None) for c in MOVESOUTPUT_COLUMNS}
            for row in mine.itertuples(index=False)]


def _output_records(path: Path, options: Options) -> list[dict]:
    import pandas as pd

    if not 0 < options.run_id < 65536:
        raise FleetsimInputError(f"--moves-run-id: MOVES' MOVESRunID, 1..65535, got "
                                 f"{options.run_id}")
    return output_records(pd.read_parquet(path), options.method, options.run_id)


def _write_output(connection, db, key: str, table: tuple, records: list[dict], options: Options):
    """Check MOVESOutput's rows against the table; return the write, which returns its line."""
    import sqlalchemy

    actual, columns = table
    run_id = options.run_id
    held = connection.execute(sqlalchemy.text(
        f"SELECT COUNT(*) FROM `{actual}` WHERE `MOVESRunID` = :r"), {"r": run_id}).scalar()
    if held and not options.force:
        raise FleetsimInputError(f"{key}: {OUTPUT_TABLE} already holds {held} rows of "
                                 f"MOVESRunID {run_id}; --force replaces them, or "
                                 "--moves-run-id N writes them as another run")


    def write() -> str:
        if held:
            connection.execute(sqlalchemy.text(
                f"DELETE FROM `{actual}` WHERE `MOVESRunID` = :r"), {"r": run_id})
        _insert(connection, actual, columns, MOVESOUTPUT_COLUMNS, records)
        replaced = f", replacing {held}" if held else ""
        return (f"wrote {len(records)} {options.method} rows into {OUTPUT_TABLE} of {db.safe} "
                f"as MOVESRunID {run_id}{replaced}")
    return write


def export_database(run_dir, url: str, options: Options = Options()) -> list[str]:
    """Write a run's rows into each MOVES table a database has (``--database``).

    Parameters
    ----------
    run_dir : path
        A run folder of a run with MOVES fleets.
    url : str
        The database's SQLAlchemy URL (``mariadb+pymysql://user@host/db``); the password may
        come from ``FLEETSIM_MOVES_DB_PASSWORD``.
    options : Options
        ``--force``, and MOVESOutput's method and MOVESRunID.

    Returns
    -------
    list of str
        A line per table saying what was written where (the password hidden).
    """
    key = "--database"
    run_dir = _run_folder(run_dir)
    have = {n: run_dir / n for n in (MOVES_FILE_NAME, OUTPUT_FILE) if (run_dir / n).is_file()}
    if not have:
        _run_file(run_dir, MOVES_FILE_NAME)  # the run has no MOVES fleet: say so
    db = _open(url, key)
    plans = []
    if MOVES_FILE_NAME in have and TABLE.lower() in db.tables or OUTPUT_TABLE.lower() \
            not in db.tables:
        plans.append(("coeffs", _moves_table(db, key, TABLE, MOVES_COLUMNS),
                      _coeff_records(_run_file(run_dir, MOVES_FILE_NAME))))
    lines = []
    if OUTPUT_TABLE.lower() in db.tables and (OUTPUT_FILE in have or not plans):
        plans.append(("output", _moves_table(db, key, OUTPUT_TABLE, MOVESOUTPUT_COLUMNS),
                      _output_records(_run_file(run_dir, OUTPUT_FILE), options)))
    elif OUTPUT_TABLE.lower() in db.tables:
        lines.append(f"wrote nothing into {OUTPUT_TABLE} of {db.safe}: the run has no "
                     f"{OUTPUT_FILE} ({WHY[OUTPUT_FILE]})")
    with db.engine.begin() as connection:  # every table checked, then every table written
        writes = [_write_coeffs(connection, db, key, table, records, options.force)
                  if kind == "coeffs" else
                  _write_output(connection, db, key, table, records, options)
                  for kind, table, records in plans]
        return [write() for write in writes] + lines


def export_output(run_dir, url: str, options: Options = Options()) -> str:
    """Write one method's movesOutput rows into a MOVES output database's MOVESOutput.

    Parameters
    ----------
    run_dir : path
        A run folder that holds ``moves_output.parquet`` (a run with MOVES fleets of a known
        population).
    url : str
        The output database's SQLAlchemy URL (``--output-database``).
    options : Options
        The method whose rows go in (default every vehicle simulated), their MOVESRunID, and
        whether rows of that MOVESRunID are replaced.

    Returns
    -------
    str
        One line saying what was written where (the password hidden).
    """
    key = "--output-database"
    records = _output_records(_run_file(_run_folder(run_dir), OUTPUT_FILE), options)
    db = _open(url, key)
    table = _moves_table(db, key, OUTPUT_TABLE, MOVESOUTPUT_COLUMNS)
    with db.engine.begin() as connection:
        return _write_output(connection, db, key, table, records, options)()
