"""The run folder, written atomically: beside the target, then renamed into place.

A failed run leaves nothing half-written; an existing folder is replaced only with ``force``, and
only if it is a fleetsim run folder (the rules live in :mod:`fleetsim.io.folders`).
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from fleetsim.errors import FleetsimInputError, FleetsimOutputError
from fleetsim.interrupts import Committed
from fleetsim.io import schema as sch
from fleetsim.io.folders import (
    MANIFEST,
    MARKER,
    SEAL,
    PartialFolder,
    check_place,
    check_target,
    hold_signals,
    make_parents,
    move_into_place,
    not_a_run_folder,
    remove_empty,
    sealed_manifest,
    sha256_file,
)
from fleetsim.version import __version__

__all__ = ["RunWriter", "check_target", "rewrite", "table_files", "write_part"]


#: Rows per Parquet row group of a streamed table. Rows are re-cut to this size as they arrive,
#: so the files do not depend on how the run was chunked.
ROW_GROUP_ROWS = 1 << 20
#: Appends queued on the I/O thread at most, one chunk's two tables; the next waits (bounded
#: memory: each holds one chunk's rows or results).
IN_FLIGHT = 2


class RunWriter:
    """Streams Parquet tables into a hidden sibling folder and renames it into place on commit."""

    def __init__(self, out_dir: Path, *, force: bool, scenario_sha256: str, protect=(),
                 key: str = "--out"):
        self.out_dir = Path(out_dir)
        self.force, self.key = force, key
        #: The replaced folder's manifest as read once this writer held the target's lock: the
        #: commit replaces that folder only if it is unchanged (:func:`rewrite`).
        self.expect_manifest: bytes | None = None
        check_target(self.out_dir, force, protect, key=key)
        self.created = make_parents(self.out_dir.parent, key)
        self.partial = self.tmp = None
        try:
            # locked: no other run writes this target
            self.partial = PartialFolder(self.out_dir, key=key)
            check_target(self.out_dir, force, protect, key=key)  # again, now no run can change it
        except OSError as exc:
            self._discard()
            raise self.os_error(exc) from None
        except BaseException:
            # Refused on the second look too (another run's folder appeared meanwhile): the
            # partial folder goes, not only its lock.
            self._discard()
            raise
        self.tmp = self.partial.path
        self.sha = scenario_sha256
        # The streamed tables belong to the I/O thread: it lays out their rows (when given a
        # function), converts, encodes and writes the row groups, closes the files and hashes
        # them for the manifest, in the order asked, while the run goes on. NumPy's copies,
        # pyarrow's writer and hashlib release the GIL, so the other core does it. At most
        # IN_FLIGHT appends wait, so memory stays bounded by a few chunks' rows.
        self.streams: dict[str, pq.ParquetWriter] = {}
        self.pending: dict[str, list[pa.Table]] = {}
        self.rows: dict[str, int] = {}
        self.io = ThreadPoolExecutor(1, thread_name_prefix="fleetsim-io")
        self.queued: list[Future] = []
        self.hashes: dict[Path, Future | str] = {}

    def path(self, name: str) -> Path:
        return self.tmp / name

    def _submit(self, fn, *args, bounded: bool = True) -> Future:
        """Queue I/O on the writer's thread, once fewer than IN_FLIGHT writes wait (``bounded``);
        an error raised there is raised here, at the next call or at ``drain``."""
        while bounded and len(self.queued) >= IN_FLIGHT:
            self.queued.pop(0).result()
        future = self.io.submit(fn, *args)
        self.queued.append(future)
        return future

    def drain(self) -> None:
        """Wait for every queued write (and raise its error)."""
        while self.queued:
            self.queued.pop(0).result()

    def append(self, table: str, data) -> None:
        """Append rows to a streamed table; full row groups are written as they fill.

        ``data`` is the columns, or a function of no arguments that returns them: it is then
        called on the I/O thread, so laying the rows out costs this thread nothing (the arrays
        it reads must not change afterwards)."""
        self._submit(self._append_now, table, data)

    def _append_now(self, table: str, data) -> None:  # on the I/O thread
        arrow = sch.to_arrow(table, data() if callable(data) else data, self.sha)
        if table not in self.streams:
            self.streams[table] = pq.ParquetWriter(
                self.path(f"{table}.parquet"), arrow.schema,
                use_dictionary=sch.dictionary_columns(arrow.schema))
        pending = self.pending.setdefault(table, [])
        pending.append(arrow)
        self.rows[table] = self.rows.get(table, 0) + arrow.num_rows
        buffered = sum(t.num_rows for t in pending)
        if buffered >= ROW_GROUP_ROWS:
            whole = pa.concat_tables(pending)
            cut = buffered // ROW_GROUP_ROWS * ROW_GROUP_ROWS
            self.streams[table].write_table(whole.slice(0, cut), ROW_GROUP_ROWS)
            self.pending[table] = [whole.slice(cut)]

    def _close_streams_now(self) -> None:  # on the I/O thread, after every append asked
        """Write what is buffered of each streamed table, close its file and hash it."""
        for table in list(self.streams):
            writer = self.streams.pop(table)
            pending = [t for t in self.pending.pop(table, []) if t.num_rows]
            if pending:
                writer.write_table(pa.concat_tables(pending), ROW_GROUP_ROWS)
            writer.close()
            path = self.path(f"{table}.parquet")
            self.hashes[path] = sha256_file(path)

    def _hash_soon(self, path: Path) -> None:
        self.hashes[path] = self.io.submit(sha256_file, path)

    def write(self, table: str, data) -> None:
        """Write a whole (small) table in one go, on this thread: the file is whole on disk when
        this returns (the figure process reads these tables at once), without waiting for the
        streamed tables queued on the I/O thread."""
        arrow = sch.to_arrow(table, data, self.sha)
        _write_whole(arrow, self.path(f"{table}.parquet"))
        self.rows[table] = arrow.num_rows
        self._hash_soon(self.path(f"{table}.parquet"))

    def write_empty(self, table: str) -> None:
        schema = sch.schema(table, self.sha)
        pq.write_table(pa.Table.from_pylist([], schema=schema), self.path(f"{table}.parquet"))
        self.rows[table] = 0
        self._hash_soon(self.path(f"{table}.parquet"))

    def close_streams(self, wait: bool = True) -> None:
        """Close every streamed table; with ``wait``, return once the files are whole on disk
        (else the I/O thread finishes them while the caller goes on: :meth:`finished_files`
        and :meth:`commit` wait for them). Queued after every append, not held back by
        IN_FLIGHT: the rows are in memory already."""
        self._submit(self._close_streams_now, bounded=False)
        if wait:
            self.drain()

    def finished_files(self, table: str) -> list[Path]:
        """:func:`table_files` of a table, once every queued write is on disk."""
        self.drain()
        return table_files(self.tmp, table)

    def commit(self, manifest: dict) -> Path:
        """Close everything, write the manifest with file hashes, and move the folder into place."""
        self.close_streams()
        files, sizes = {}, {}
        for p in sorted(self.tmp.rglob("*")):
            if p.is_file() and p != self.tmp / MARKER:
                done = self.hashes.get(p)
                if isinstance(done, Future):
                    done = done.result()
                rel = str(p.relative_to(self.tmp))
                files[rel] = done or sha256_file(p)
                sizes[rel] = p.stat().st_size
        self._stop_io()
        # Every folder fleetsim writes (run, sweep, reconstruct) says so, with each file's hash
        # and size: --force may replace it only while every file is as written.
        manifest = {"fleetsim_version": __version__, **manifest, "row_counts": self.rows,
                    "files_sha256": files, "files_bytes": sizes}
        (self.tmp / MANIFEST).write_text(sealed_manifest(manifest), encoding="utf-8")
        noted = move_into_place(self.tmp, self.out_dir, self.force, self.key,
                                self.expect_manifest)
        # Folders made for a path such as y/../z hold nothing of the run: they go, and the
        # run's path is then given without them.
        held = self.out_dir.resolve()
        spare = [d for d in self.created if d.resolve() not in held.parents]
        if spare:
            self.out_dir = self.out_dir.parent.resolve() / self.out_dir.name
        self.created = spare
        self._release()
        if noted:  # a signal came during the rename: the folder is complete, and says so
            raise Committed(noted[0], self.out_dir)
        return self.out_dir

    def _stop_io(self) -> None:
        self.io.shutdown(wait=True, cancel_futures=True)
        self.queued.clear()
        self.hashes.clear()

    def _discard(self) -> None:
        """Remove the partial folder made so far (nothing is written in it yet), then release."""
        if self.partial is not None:
            self.partial.remove()
        self._release()

    def _release(self) -> None:
        if self.partial is not None:
            self.partial.release()
            self.partial = None
        remove_empty(self.created)

    def os_error(self, exc: OSError) -> FleetsimOutputError:
        """The file system's refusal (read-only, full, no permission) as one line naming
        ``--out`` and the file being written, not the hidden partial folder."""
        where = ""
        name = getattr(exc, "filename", None)
        if name and self.tmp is not None:
            try:
                where = f" ({Path(name).relative_to(self.tmp)})"
            except ValueError:
                where = ""
        reason = exc.strerror or (str(exc).splitlines() or [type(exc).__name__])[0]
        error = FleetsimOutputError(f"{self.key}: cannot write {self.out_dir}{where}: {reason}")
        error.errno = exc.errno
        return error

    def abort(self) -> Path | None:
        """Remove the partial folder, with SIGINT and SIGTERM ignored until it is done; returns
        the folder if it could not be removed (else None). Called while unwinding an error."""
        with hold_signals(deliver=False):
            # First the I/O thread: no write may still be under way on a file closed or
            # removed, and no thread may still read a file of the folder being removed.
            self._stop_io()
            for writer in self.streams.values():
                try:
                    writer.close()
                except Exception:  # noqa: BLE001 - best effort while unwinding another error
                    pass
            self.streams.clear()
            self.pending.clear()
            left = None if self.partial is None or self.partial.remove() else self.tmp
            self._release()
        return left


def rewrite(run_dir, key: str = "RUN_DIR") -> tuple[RunWriter, dict]:
    """A writer that replaces a finished run folder by a new version of it (``fleetsim plot``),
    by the rules a run's ``--force`` follows, and the folder's manifest.

    The folder must be a run folder exactly as fleetsim wrote it (:func:`not_a_run_folder`);
    the writer holds the target's lock (no run writes it meanwhile, and none starts), and its
    partial folder holds the run's files except its figures (hard links where the file system
    allows them, else copies: nothing is ever written into them). The caller adds what it
    writes and commits; the commit replaces the folder only if it is still what was read.
    """
    run_dir = Path(run_dir)
    if run_dir.is_symlink() or not run_dir.is_dir():
        raise FleetsimInputError(f"{key}: {run_dir} is not a folder")
    if run_dir.name in ("", ".."):  # "." or "..": the folder's own name, for its partial's
        run_dir = Path(os.path.normpath(run_dir.absolute()))
    check_place(run_dir, key=key)  # not the working folder; an interrupted commit finished
    reason = not_a_run_folder(run_dir)
    if reason:
        raise FleetsimInputError(f"{key}: {run_dir} is not a fleetsim run folder as fleetsim "
                                 f"wrote it ({reason}); nothing was written")
    writer = RunWriter(run_dir, force=True, scenario_sha256="", key=key)
    try:
        writer.expect_manifest = (run_dir / MANIFEST).read_bytes()
        data = json.loads(writer.expect_manifest)
        for rel, digest in data["files_sha256"].items():
            if Path(rel).parts[0] == "figures":
                continue
            target = writer.tmp / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.link(run_dir / rel, target, follow_symlinks=False)
            except OSError:
                shutil.copyfile(run_dir / rel, target, follow_symlinks=False)
            writer.hashes[target] = digest
        writer.rows = dict(data.get("row_counts") or {})
    except BaseException as exc:
        writer.abort()
        if isinstance(exc, OSError):
            raise writer.os_error(exc) from None
        raise
    kept = {k: v for k, v in data.items()
            if k not in ("fleetsim_version", "row_counts", "files_sha256", "files_bytes", SEAL)}
    return writer, kept


def write_part(folder: Path, table: str, name: str, data, scenario_sha256: str) -> Path:
    """Write one part of a partitioned table atomically: a retried task replaces its own part.

    Parts live in ``folder/<table>/<name>.parquet`` and use the same fixed row groups as the
    streamed files.
    """
    target = Path(folder) / table / f"{name}.parquet"
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.{os.getpid()}-{uuid.uuid4().hex}")
    _write_whole(sch.to_arrow(table, data, scenario_sha256), tmp)
    os.replace(tmp, target)
    return target


def _write_whole(arrow: pa.Table, path: Path) -> None:
    """A whole table in one file, with the streamed files' row groups and dictionaries."""
    pq.write_table(arrow, path, row_group_size=ROW_GROUP_ROWS,
                   use_dictionary=sch.dictionary_columns(arrow.schema))


def table_files(folder: Path, table: str) -> list[Path]:
    """The file of a table, or its parts in order (the dask engine writes parts)."""
    single = Path(folder) / f"{table}.parquet"
    if single.is_file():
        return [single]
    return sorted((Path(folder) / table).glob("*.parquet"))
