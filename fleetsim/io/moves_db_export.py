"""A run's tables written back into a MOVES database: ``fleetsim export RUN --database URL``.

The run's ``cumtvvcoeffs_moves.csv`` rows (MOVES' cumTVVCoeffs schema, its fits as MOVES
expressions) go into the ``cumTVVCoeffs`` table of a MOVES input database on a MariaDB/MySQL
server, in one transaction. Nothing is created: the table must exist with MOVES' columns in
MOVES' order (the command refuses, naming the table and the first column that differs), and a
row whose key (regClassID, modelYearGroupID, ageGroupID, polProcessID) is there already is
replaced only with ``--force``. MOVES' ``MOVESOutput`` rows are not written yet: fleetsim does
not compute MOVES' final weighting (TVV-8/9) yet.
"""

from __future__ import annotations

from pathlib import Path

from fleetsim.errors import FleetsimInputError
from fleetsim.io.folders import not_a_run_folder
from fleetsim.io.moves_export import MOVES_COLUMNS, MOVES_FILE_NAME

TABLE = "cumTVVCoeffs"
KEY_COLUMNS = ("regClassID", "modelYearGroupID", "ageGroupID", "polProcessID")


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

    from fleetsim.moves.database import SqlDatabase

    run_dir = Path(run_dir)
    why = not_a_run_folder(run_dir) if run_dir.is_dir() else "it is not a folder"
    if why:
        raise FleetsimInputError(f"RUN_DIR: {run_dir} is not a fleetsim run folder: {why}")
    path = run_dir / MOVES_FILE_NAME
    if not path.is_file():
        raise FleetsimInputError(f"RUN_DIR: {run_dir} has no {MOVES_FILE_NAME} (a run with "
                                 "moves_fleet groups writes it)")
    if "://" not in str(url):
        raise FleetsimInputError("--database: a MOVES database's URL, e.g. "
                                 "mariadb+pymysql://user@host:3306/movesinput")
    db = SqlDatabase(url, key="--database")  # the moves-db extra's one-line error first
    import sqlalchemy

    actual = db.tables.get(TABLE.lower())
    if actual is None:
        raise FleetsimInputError(f"--database: {db.safe} has no {TABLE} table; fleetsim creates "
                                 "none: create it with MOVES' schema (docs/conventions.md)")
    columns = [c["name"] for c in sqlalchemy.inspect(db.engine).get_columns(actual)]
    for i, (have, want) in enumerate(zip([*columns, None], [*MOVES_COLUMNS, None])):
        if (have or "").lower() != (want or "").lower():
            raise FleetsimInputError(
                f"--database: {TABLE}: column {i + 1} is {have!r}, MOVES' schema has {want!r} "
                f"({len(MOVES_COLUMNS)} columns: {', '.join(MOVES_COLUMNS[:4])}, …)")
    rows = pd.read_csv(path, dtype={"tvvEquation": str, "leakEquation": str})
    records = [{c: (None if pd.isna(v) else v.item() if hasattr(v, "item") else v)
                for c, v in zip(MOVES_COLUMNS, row)}
               for row in rows[list(MOVES_COLUMNS)].itertuples(index=False)]
    quoted = ", ".join(f"`{c}`" for c in columns)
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
        values = ", ".join(f":{c}" for c in MOVES_COLUMNS)
        connection.execute(sqlalchemy.text(f"INSERT INTO `{actual}` ({quoted}) VALUES "
                                           f"({values})"), records)
    replaced = f", {len(there)} of them replaced" if there else ""
    return f"wrote {len(records)} rows into {TABLE} of {db.safe}{replaced}"
