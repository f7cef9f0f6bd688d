"""A MOVES database as a scenario's source of MOVES inputs: ``[moves] database = ...``.

Either a MOVES database on a MariaDB (or MySQL) server, named by an SQLAlchemy URL
(``mariadb+pymysql://user@host:3306/my_cdb``; ``?unix_socket=/path`` reaches a local server
through its socket), or a folder of CSV files named after MOVES' tables (``ZoneMonthHour.csv``,
``zonemonthhour.csv``: case does not matter), with MOVES' column names, as MOVES' County Data
Manager imports and exports them. Table and column names are matched without regard to case,
as MOVES' own MariaDB (``lower_case_table_names=1``) matches them.

The server needs the optional extra ``pip install 'fleetsim[moves-db]'`` (SQLAlchemy and
PyMySQL, pure Python). The password is never printed: put it in the environment variable
``FLEETSIM_MOVES_DB_PASSWORD`` rather than in the URL (the scenario's text is kept in the run's
manifest).
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from fleetsim.errors import FleetsimInputError
from fleetsim.moves.tables import CUMTVVCOEFFS_COLUMNS

#: MOVES' tables fleetsim reads, with the columns it needs in MOVES' spelling
#: (MOVES' CreateDefault.sql; docs/conventions.md "MOVES databases").
TABLES = {
    "County": ("countyID", "stateID", "barometricPressure"),
    "Zone": ("zoneID", "countyID"),
    "ZoneMonthHour": ("monthID", "zoneID", "hourID", "temperature", "relHumidity"),
    "SourceTypeAgeDistribution": ("sourceTypeID", "yearID", "ageID", "ageFraction"),
    "SourceTypeYear": ("yearID", "sourceTypeID", "sourceTypePopulation"),
    "AVFT": ("sourceTypeID", "modelYearID", "fuelTypeID", "engTechID", "fuelEngFraction"),
    "FuelSupply": ("fuelRegionID", "fuelYearID", "monthGroupID", "fuelFormulationID",
                   "marketShare"),
    "FuelFormulation": ("fuelFormulationID", "fuelSubtypeID", "RVP", "ETOHVolume"),
    "RegionCounty": ("regionID", "countyID", "regionCodeID", "fuelYearID"),
    "MonthOfAnyYear": ("monthID", "monthGroupID"),
    "Year": ("yearID", "fuelYearID"),
    "IMCoverage": ("polProcessID", "countyID", "yearID", "sourceTypeID", "fuelTypeID",
                   "begModelYearID", "endModelYearID", "inspectFreq", "testStandardsID",
                   "useIMyn", "complianceFactor"),
    "IMFactor": ("polProcessID", "inspectFreq", "testStandardsID", "sourceTypeID", "fuelTypeID",
                 "IMModelYearGroupID", "ageGroupID", "IMFactor"),
    "cumTVVCoeffs": CUMTVVCOEFFS_COLUMNS,
    # A MOVES execution database's activity, where a user copies it (moves_output's factors).
    "SourceHours": ("hourDayID", "monthID", "yearID", "ageID", "linkID", "sourceTypeID",
                    "sourceHours"),
    "OpModeDistribution": ("sourceTypeID", "hourDayID", "linkID", "polProcessID", "opModeID",
                           "opModeFraction"),
}
PASSWORD_VARIABLE = "FLEETSIM_MOVES_DB_PASSWORD"
KEY = "moves.database"


def open_database(location: str, base_dir: Path = Path(".")):
    """Return the MOVES database at ``location``: a :class:`CsvFolder` or :class:`SqlDatabase`.

    Parameters
    ----------
    location : str
        An SQLAlchemy URL (it has ``://``) or a folder's path (relative to ``base_dir``).
    base_dir : Path
        The scenario file's folder.

    Returns
    -------
    CsvFolder or SqlDatabase
    """
    if "://" in location:
        return SqlDatabase(location)
    path = Path(location).expanduser()
    path = path if path.is_absolute() else Path(base_dir) / path
    if not path.is_dir():
        raise FleetsimInputError(f"{KEY}: {location!r} is not a folder of MOVES tables (CSV) "
                                 "nor a database URL (mariadb+pymysql://user@host/db)")
    return CsvFolder(path, location)


def _canonical(name: str, frame: pd.DataFrame, where: str) -> pd.DataFrame:
    """The frame with MOVES' spelling of the columns fleetsim reads; refuse a missing one."""
    wanted = TABLES[name]
    lower = {c.lower(): c for c in frame.columns}
    missing = [c for c in wanted if c.lower() not in lower]
    if missing:
        raise FleetsimInputError(f"{KEY}: {name} ({where}): missing column {missing[0]!r}; "
                                 f"fleetsim reads {', '.join(wanted)}")
    return frame.rename(columns={lower[c.lower()]: c for c in wanted})[list(wanted)]


class CsvFolder:
    """MOVES' tables as CSV files in one folder (``<table>.csv``, any case)."""

    def __init__(self, path: Path, written: str | None = None):
        self.path = path
        #: the folder as the scenario names it (relative to the scenario's folder), for labels
        #: that read the same on every machine
        self.written = written if written is not None else str(path)
        self.files = {p.stem.lower(): p for p in sorted(path.iterdir())
                      if p.suffix.lower() == ".csv" and p.is_file()}

    @property
    def label(self) -> str:
        """Return where the tables come from, for the manifest and the summary."""
        return f"folder {self.written}"

    def table(self, name: str) -> pd.DataFrame | None:
        """Return MOVES table ``name`` with MOVES' column names, or None when it is absent."""
        path = self.files.get(name.lower())
        if path is None:
            return None
        try:
            frame = pd.read_csv(path, index_col=False)
        except (ValueError, OSError) as exc:
            raise FleetsimInputError(f"{KEY}: {name} ({path.name}): not a readable CSV table: "
                                     f"{exc}") from None
        return _canonical(name, frame, path.name)


class SqlDatabase:
    """A MOVES database on a MariaDB/MySQL server, through SQLAlchemy."""

    def __init__(self, url: str, key: str = KEY):
        self.key = key
        try:
            import sqlalchemy
        except ImportError:
            raise FleetsimInputError(f"{self.key}: reading a database server needs the moves-db "
                                     "extra: pip install 'fleetsim[moves-db]'") from None
        try:
            parsed = sqlalchemy.engine.make_url(url)
        except sqlalchemy.exc.ArgumentError:
            raise FleetsimInputError(f"{self.key}: not a database URL (e.g. "
                                     "mariadb+pymysql://user@host:3306/my_cdb)") from None
        if parsed.password is None and os.environ.get(PASSWORD_VARIABLE):
            parsed = parsed.set(password=os.environ[PASSWORD_VARIABLE])
        self.url = parsed
        self.safe = parsed.render_as_string(hide_password=True)
        try:
            self.engine = sqlalchemy.create_engine(parsed)
            with self.engine.connect() as connection:
                names = sqlalchemy.inspect(connection).get_table_names()
        except ImportError as exc:  # the URL's driver (pymysql) is not installed
            raise FleetsimInputError(f"{self.key}: {self.safe}: its driver is not installed "
                                     f"({exc.name or exc}); pip install 'fleetsim[moves-db]'"
                                     ) from None
        except sqlalchemy.exc.SQLAlchemyError as exc:
            raise FleetsimInputError(f"{self.key}: {self.safe}: {self._reason(exc)}") from None
        self.tables = {n.lower(): n for n in names}

    @staticmethod
    def _reason(exc) -> str:
        """One line for a failed connection, without the URL (its password) in it."""
        orig = getattr(exc, "orig", None)
        args = getattr(orig, "args", ()) if orig is not None else ()
        code = args[0] if args and isinstance(args[0], int) else None
        if code == 1045:
            return "the server refused the credentials"
        if code == 1049:
            return "the server has no such database"
        if code in (2002, 2003, 2005, 2006, 2013):
            return "the server did not answer"
        return f"the database could not be read ({type(orig or exc).__name__})"

    @property
    def label(self) -> str:
        """Return where the tables come from, for the manifest and the summary."""
        return f"database {self.safe}"

    def table(self, name: str) -> pd.DataFrame | None:
        """Return MOVES table ``name`` with MOVES' column names, or None when it is absent."""
        import sqlalchemy

        actual = self.tables.get(name.lower())
        if actual is None:
            return None
        try:
            with self.engine.connect() as connection:
                frame = pd.read_sql_query(sqlalchemy.text(f"SELECT * FROM `{actual}`"),
                                          connection)
        except sqlalchemy.exc.SQLAlchemyError as exc:
            raise FleetsimInputError(f"{self.key}: {name}: {self._reason(exc)}") from None
        return _canonical(name, frame, actual)
