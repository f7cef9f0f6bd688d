"""A run's tables written back into MOVES databases: ``fleetsim export RUN``.

* ``--database URL``: the run's ``cumtvvcoeffs_moves.csv`` rows (MOVES' cumTVVCoeffs schema, its
  fits as MOVES expressions) into the ``cumTVVCoeffs`` table of a MOVES input database; a row
  whose key (regClassID, modelYearGroupID, ageGroupID, polProcessID) is there already is
  replaced only with ``--force``.
* ``--output-database URL``: one method's ``moves_output.parquet`` rows (MOVES' TVV-8/9,
  analysis/moves_output.py) into the ``MOVESOutput`` table of a MOVES output database, as MOVES
  run ``--moves-run-id`` (default 1): roadTypeID 1 (off-network, where cold soak is),
  iterationID 1, the columns fleetsim does not know NULL. Rows of that MOVESRunID already there
  are replaced only with ``--force``.

Each on a MariaDB/MySQL server, each in one transaction. Nothing is created: the table must
exist with MOVES' columns in MOVES' order (the command refuses, naming the table and the first
column that differs).
"""

from __future__ import annotations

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


def _run_file(run_dir, name: str, why_missing: str) -> Path:
    run_dir = Path(run_dir)
    why = not_a_run_folder(run_dir) if run_dir.is_dir() else "it is not a folder"
    if why:
        raise FleetsimInputError(f"RUN_DIR: {run_dir} is not a fleetsim run folder: {why}")
    path = run_dir / name
    if not path.is_file():
        raise FleetsimInputError(f"RUN_DIR: {run_dir} has no {name} ({why_missing})")
    return path


def _moves_table(url: str, key: str, table: str, want: tuple[str, ...]):
    """The database and its ``table``'s own name, once its columns are MOVES' in MOVES' order."""
    if "://" not in str(url):
        raise FleetsimInputError(f"{key}: a MOVES database's URL, e.g. "
                                 "mariadb+pymysql://user@host:3306/movesinput")
    from fleetsim.moves.database import SqlDatabase

    db = SqlDatabase(url, key=key)  # the moves-db extra's one-line error first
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
    return db, actual, columns


def _insert(connection, actual: str, columns: list[str], names, records) -> None:
    import sqlalchemy

    quoted = ", ".join(f"`{c}`" for c in columns)
    values = ", ".join(f":{c}" for c in names)
    connection.execute(sqlalchemy.text(f"INSERT INTO `{actual}` ({quoted}) VALUES ({values})"),
                       records)


def _plain(v):
    import pandas as pd

    return None if pd.isna(v) else v.item() if hasattr(v, "item") else v


def export_coeffs(run_dir, url: str, force: bool = False) -> str:
    """Write a run's cumTVVCoeffs rows into a MOVES input database.

    Parameters
    ----------
    run_dir : path
        A run folder of a run with MOVES fleets (it holds ``cumtvvcoeffs_moves.csv``).
    url : str
        The database's SQLAlchemy URL (``mariadb+pymysql://user@host/db``); the password may
        come from ``FLEETSIM_MOVES_DB_PASSWORD``.
    force : bool
        Replace rows whose key is in the table already.

    Returns
    -------
    str
        One line saying what was written where (the password hidden).
    """
    import pandas as pd
    import sqlalchemy

    path = _run_file(run_dir, MOVES_FILE_NAME, "a run with moves_fleet groups writes it")
    db, actual, columns = _moves_table(url, "--database", TABLE, MOVES_COLUMNS)
    rows = pd.read_csv(path, dtype={"tvvEquation": str, "leakEquation": str})
    records = [{c: _plain(v) for c, v in zip(MOVES_COLUMNS, row)}
               for row in rows[list(MOVES_COLUMNS)].itertuples(index=False)]
    where = " AND ".join(f"`{c}` = :{c}" for c in KEY_COLUMNS)
    keys = ", ".join(f"`{c}`" for c in KEY_COLUMNS)
    with db.engine.begin() as connection:
        # The table's keys read once, not one query a row.
        held = {tuple(row) for row in connection.execute(sqlalchemy.text(
            f"SELECT {keys} FROM `{actual}`"))}
        there = [{c: r[c] for c in KEY_COLUMNS} for r in records
                 if tuple(r[c] for c in KEY_COLUMNS) in held]
        if there and not force:
            first = ", ".join(f"{c} {there[0][c]}" for c in KEY_COLUMNS)
            raise FleetsimInputError(f"--database: {TABLE} already holds {len(there)} of the "
                                     f"run's {len(records)} keys (first: {first}); --force "
                                     "replaces them")
        if there:
            connection.execute(sqlalchemy.text(f"DELETE FROM `{actual}` WHERE {where}"), there)
        _insert(connection, actual, columns, MOVES_COLUMNS, records)
    replaced = f", {len(there)} of them replaced" if there else ""
    return f"wrote {len(records)} rows into {TABLE} of {db.safe}{replaced}"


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


def export_output(run_dir, url: str, method: str = "per-vehicle", run_id: int = 1,
                  force: bool = False) -> str:
    """Write one method's movesOutput rows into a MOVES output database's MOVESOutput.

    Parameters
    ----------
    run_dir : path
        A run folder that holds ``moves_output.parquet`` (a run with MOVES fleets of a known
        population).
    url : str
        The output database's SQLAlchemy URL.
    method : str
        The method whose rows go in (fleet_hourly's method; default every vehicle simulated).
    run_id : int
        The MOVESRunID the rows take.
    force : bool
        Replace the rows of that MOVESRunID the table holds already.

    Returns
    -------
    str
        One line saying what was written where (the password hidden).
    """
    import pandas as pd
    import sqlalchemy

    path = _run_file(run_dir, OUTPUT_FILE, "a run with moves_fleet groups of a known "
                                           "population writes it")
    if not 0 < run_id < 65536:
        raise FleetsimInputError(f"--moves-run-id: MOVES' MOVESRunID, 1..65535, got {run_id}")
    records = output_records(pd.read_parquet(path), method, run_id)
    db, actual, columns = _moves_table(url, "--output-database", OUTPUT_TABLE,
                                       MOVESOUTPUT_COLUMNS)
    with db.engine.begin() as connection:
        held = connection.execute(sqlalchemy.text(
            f"SELECT COUNT(*) FROM `{actual}` WHERE `MOVESRunID` = :r"), {"r": run_id}).scalar()
        if held and not force:
            raise FleetsimInputError(f"--output-database: {OUTPUT_TABLE} already holds {held} "
                                     f"rows of MOVESRunID {run_id}; --force replaces them, or "
                                     "--moves-run-id N writes them as another run")
        if held:
            connection.execute(sqlalchemy.text(
                f"DELETE FROM `{actual}` WHERE `MOVESRunID` = :r"), {"r": run_id})
        _insert(connection, actual, columns, MOVESOUTPUT_COLUMNS, records)
    replaced = f", replacing {held}" if held else ""
    return (f"wrote {len(records)} {method} rows into {OUTPUT_TABLE} of {db.safe} as "
            f"MOVESRunID {run_id}{replaced}")
