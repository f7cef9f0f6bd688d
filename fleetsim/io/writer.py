"""The run folder, written atomically: beside the target, then renamed into place.

A failed run leaves nothing half-written; an existing folder is replaced only with ``force``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from fleetsim.errors import FleetsimInputError
from fleetsim.io import schema as sch


def check_target(out_dir: Path, force: bool) -> None:
    """Refuse to overwrite an existing run folder unless ``force``."""
    if out_dir.exists() and not force:
        raise FleetsimInputError(f"--out: {out_dir} exists; pass --force to replace it")
    if out_dir.exists() and not out_dir.is_dir():
        raise FleetsimInputError(f"--out: {out_dir} exists and is not a folder")


class RunWriter:
    """Streams Parquet tables into a hidden sibling folder and renames it into place on commit."""

    def __init__(self, out_dir: Path, *, force: bool, scenario_sha256: str):
        self.out_dir = Path(out_dir)
        check_target(self.out_dir, force)
        self.out_dir.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = self.out_dir.parent / f".{self.out_dir.name}.partial-{os.getpid()}"
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.tmp.mkdir()
        self.sha = scenario_sha256
        self.streams: dict[str, pq.ParquetWriter] = {}
        self.rows: dict[str, int] = {}

    def path(self, name: str) -> Path:
        return self.tmp / name

    def append(self, table: str, data, file_name: str | None = None) -> None:
        """Append one row group to a streamed table (opened on first use)."""
        arrow = sch.to_arrow(table, data, self.sha)
        if table not in self.streams:
            self.streams[table] = pq.ParquetWriter(self.path(file_name or f"{table}.parquet"),
                                                   arrow.schema)
        self.streams[table].write_table(arrow)
        self.rows[table] = self.rows.get(table, 0) + arrow.num_rows

    def write(self, table: str, data) -> None:
        """Write a whole (small) table in one go."""
        self.append(table, data)
        self.streams.pop(table).close()

    def write_empty(self, table: str) -> None:
        schema = sch.schema(table, self.sha)
        pq.write_table(pa.Table.from_pylist([], schema=schema), self.path(f"{table}.parquet"))
        self.rows[table] = 0

    def close_streams(self) -> None:
        for writer in self.streams.values():
            writer.close()
        self.streams.clear()

    def commit(self, manifest: dict) -> Path:
        """Close everything, write the manifest with file hashes, and move the folder into place."""
        self.close_streams()
        files = {}
        for p in sorted(self.tmp.rglob("*")):
            if p.is_file():
                files[str(p.relative_to(self.tmp))] = _sha256(p)
        manifest = {**manifest, "row_counts": self.rows, "files_sha256": files}
        (self.tmp / "manifest.json").write_text(json.dumps(manifest, indent=2, default=str) + "\n")
        old = None
        if self.out_dir.exists():
            old = self.out_dir.parent / f".{self.out_dir.name}.old-{os.getpid()}"
            self.out_dir.rename(old)
        self.tmp.rename(self.out_dir)
        if old is not None:
            shutil.rmtree(old)
        return self.out_dir

    def abort(self) -> None:
        for writer in self.streams.values():
            try:
                writer.close()
            except Exception:  # noqa: BLE001 - best effort while unwinding another error
                pass
        self.streams.clear()
        shutil.rmtree(self.tmp, ignore_errors=True)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
