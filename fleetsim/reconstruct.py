"""``fleetsim reconstruct``: a SHED record file in, its TVG–TVV points and a manifest written
into a run folder (the physics is :func:`fleetsim.analysis.shed.reconstruct`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from fleetsim.analysis.shed import (
    BREAKTHROUGH_SHARE,
    RECORD_COLUMNS,
    ShedResult,
    reconstruct,
)
from fleetsim.errors import FleetsimInputError, describe_cell, input_file
from fleetsim.io.folders import note_left
from fleetsim.io.writer import RunWriter, check_target
from fleetsim.tables import check_csv_rows


def read_record(path: Path) -> pd.DataFrame:
    path = input_file("RECORD", path)
    try:
        check_csv_rows(path, "RECORD")
        df = pd.read_csv(path, index_col=False, keep_default_na=False, na_values=[""])
    except FleetsimInputError:
        raise
    except FileNotFoundError:
        raise FleetsimInputError(f"RECORD: file not found: {path}") from None
    except Exception as exc:  # noqa: BLE001 - any parse failure is the user's malformed file
        raise FleetsimInputError(f"RECORD: {path.name}: cannot read it: {exc}") from None
    missing = [c for c in RECORD_COLUMNS if c not in df]
    if missing:
        raise FleetsimInputError(f"RECORD: {path.name}: missing column {missing[0]!r}; "
                                 f"needs {', '.join(RECORD_COLUMNS)}")
    for c in RECORD_COLUMNS:
        values = pd.to_numeric(df[c], errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy())
        if len(bad):
            raise FleetsimInputError(f"RECORD: {path.name}: row {bad[0] + 2} column {c}: must be "
                                     f"a number, got {describe_cell(df[c].iloc[bad[0]])}")
        df[c] = values.astype(float)
    return df


def reconstruct_file(record, *, out=None, force: bool = False, **test) -> ShedResult:
    """Read a record CSV, reconstruct it, and write ``shed_points.parquet`` and a manifest."""
    record = Path(record)
    df = read_record(record)
    # In the current folder, like every other output: never beside a bundled record.
    out = Path(out) if out else Path(f"{record.stem}-tvg-tvv")
    check_target(out, force, [record])
    result = reconstruct(df["time_h"], df["temp_f"], df["breakthrough_g"], **test)
    writer = RunWriter(out, force=force, scenario_sha256="", protect=[record])
    try:
        writer.write("shed_points", result.points)
        path = writer.commit({"record": str(record), "test": test,
                              "breakthrough_share": BREAKTHROUGH_SHARE,
                              "breakthrough_point_g": result.breakthrough_point_g,
                              "fraction_2pct": result.fraction_2pct, "onset_g": result.onset_g,
                              "capacity_fraction": result.capacity_fraction})
    except BaseException as exc:
        note_left(exc, writer.abort())
        if isinstance(exc, OSError):
            raise writer.os_error(exc) from None
        raise
    return ShedResult(result.points, result.canister_g, result.breakthrough_point_g,
                      result.onset_g, path)
