"""Reading the user's CSV tables strictly: what every reader of a vehicle, trip or SHED table
checks before pandas parses it."""

from __future__ import annotations

import csv
from pathlib import Path

from fleetsim.errors import FleetsimInputError


def check_csv_rows(path: Path, key: str) -> None:
    """Every row of a CSV table has as many fields as its header (else one error naming it)."""
    with path.open(newline="", encoding="utf-8-sig") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if not header:
            raise FleetsimInputError(f"{key}: {path.name}: is empty (no header row)")
        names = [h.strip() for h in header]
        for name in names:
            if names.count(name) > 1:
                raise FleetsimInputError(f"{key}: {path.name}: column {name!r} appears "
                                         f"{names.count(name)} times in the header; give it once")
        for row in reader:
            if row and len(row) != len(header):
                raise FleetsimInputError(
                    f"{key}: {path.name}: row {reader.line_num} has {len(row)} fields, the "
                    f"header has {len(header)} ({', '.join(header)})")
