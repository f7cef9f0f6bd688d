"""The analysis' tables written into the run folder: what :func:`fleetsim.analysis.report.analyse`
computed, as Parquet and as the MOVES CSV files."""

from __future__ import annotations

from fleetsim.io import moves_export
from fleetsim.io.writer import RunWriter


def write_traces(writer: RunWriter, traces) -> None:
    """``traces.parquet`` (an empty table when no vehicle is traced)."""
    if traces is not None:
        writer.write("traces", traces)
    else:
        writer.write_empty("traces")


def write_group_tables(writer: RunWriter, tables) -> list[str]:
    """curves, fits, average_vehicles, cumtvvcoeffs.csv and, for runs with MOVES fleets,
    cumtvvcoeffs_moves.csv (a :class:`~fleetsim.analysis.report.GroupTables`); returns the
    tables written."""
    writer.write("curves", tables.curves)
    if tables.fits is not None:
        writer.write("fits", tables.fits)
    else:
        writer.write_empty("fits")
    writer.write("average_vehicles", tables.average_vehicles)
    if tables.coeffs:  # none with [analysis] fits = false
        moves_export.write_csv(writer.path(moves_export.FILE_NAME), tables.coeffs)
    if tables.moves_coeffs is not None:
        moves_export.write_moves_csv(writer.path(moves_export.MOVES_FILE_NAME),
                                     tables.moves_coeffs)
    return ["curves", "fits", "average_vehicles"]


def write_fleet_tables(writer: RunWriter, report) -> list[str]:
    """fleet_hourly, comparison and, where groups give a population, the inventories (totals,
    inventory, inventory_monthly) and MOVES' movesOutput rows (moves_output); returns the tables
    written."""
    writer.write("fleet_hourly", report.fleet_hourly)
    writer.write("comparison", report.comparison)
    written = ["fleet_hourly", "comparison"]
    if report.inventories is not None:
        for name, table in (("totals", report.inventories.totals),
                            ("inventory", report.inventories.daily),
                            ("inventory_monthly", report.inventories.monthly)):
            writer.write(name, table)
            written.append(name)
    if report.moves_output is not None:
        writer.write("moves_output", report.moves_output)
        written.append("moves_output")
    return written
