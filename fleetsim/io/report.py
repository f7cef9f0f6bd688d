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


def write_report(writer: RunWriter, report) -> None:
    """fleet_hourly, curves, fits, comparison, average_vehicles, cumtvvcoeffs.csv and, for runs
    with MOVES fleets, cumtvvcoeffs_moves.csv."""
    writer.write("fleet_hourly", report.fleet_hourly)
    writer.write("curves", report.curves)
    if report.fits is not None:
        writer.write("fits", report.fits)
    else:
        writer.write_empty("fits")
    writer.write("comparison", report.comparison)
    if report.totals is not None:
        writer.write("totals", report.totals)
    writer.write("average_vehicles", report.average_vehicles)
    if report.coeffs:  # none with [analysis] fits = false
        moves_export.write_csv(writer.path(moves_export.FILE_NAME), report.coeffs)
    if report.moves_coeffs is not None:
        moves_export.write_moves_csv(writer.path(moves_export.MOVES_FILE_NAME),
                                     report.moves_coeffs)
