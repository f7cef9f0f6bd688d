"""Safe run folders: what may be replaced, who is writing where, and the atomic final rename.

The rules (README, "Bad input never costs you data"):

* ``--force`` replaces only a fleetsim run folder as fleetsim wrote it: one with fleetsim's
  ``manifest.json`` in which every file has the size and sha256 its manifest records, and that
  holds nothing else. A folder holding the working directory or the scenario file is never a
  target.
* A run writes into ``.<name>.partial-<pid>-<hex8>`` beside the target. The first thing it does
  there, before writing anything, is take an exclusive ``flock`` on the folder itself and write a
  marker file (:data:`MARKER`) naming the target, the pid, the process's start time and the hex
  token. Nothing else is ever created beside the target: no lock file.
* One run at a time per target: a run refuses a target while another live run holds the lock on
  a partial folder of that target. The kernel drops a ``flock`` when its process dies, even by
  SIGKILL, so a lock is never stale.
* Leftovers are removed only when fleetsim can prove it made them, and only for the target being
  written: the exact name pattern for that target, a real folder (not a link), a marker whose
  target, pid and token match the name, and no live holder of its lock. Anything else in the
  parent is never touched, whatever its name.
* The finished folder is moved into place with ``renameat2``: ``RENAME_NOREPLACE`` when the
  target is new (a folder that appeared meanwhile is never replaced), ``RENAME_EXCHANGE`` when an
  old run folder is replaced (the target is always either the old complete folder or the new one).
* Cleanup after a failure or a signal runs with SIGINT and SIGTERM ignored (:func:`hold_signals`),
  so a second Ctrl-C cannot leave half a folder behind.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import hashlib
import json
import os
import re
import shutil
import signal
import threading
import time
import uuid
from pathlib import Path

from fleetsim.errors import FleetsimInputError

MANIFEST = "manifest.json"
#: Written first inside every partial folder (and inside an old run folder moved aside): the proof
#: that fleetsim made it. Removed before the folder becomes the run folder.
MARKER = ".fleetsim-partial.json"
_RENAME_NOREPLACE, _RENAME_EXCHANGE = 1, 2
_AT_FDCWD = -100


def _leftover_pattern(name: str) -> re.Pattern:
    return re.compile(rf"^\.{re.escape(name)}\.(?P<kind>partial|old)-(?P<pid>\d+)"
                      r"-(?P<token>[0-9a-f]{8})$")


def process_start_time(pid: int | None = None) -> int | None:
    """The process's start time in clock ticks since boot (``/proc/PID/stat`` field 22), or None."""
    try:
        stat = Path(f"/proc/{pid or os.getpid()}/stat").read_text()
        return int(stat.rsplit(")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _files_of(path: Path):
    """Every entry of a folder tree that is not a folder (links to folders included), relative."""
    for root, dirs, files in os.walk(path):
        for name in sorted(files + [d for d in dirs if os.path.islink(os.path.join(root, d))]):
            yield os.path.relpath(os.path.join(root, name), path)


def not_a_run_folder(path: Path) -> str | None:
    """Why ``path`` is not a fleetsim run folder exactly as fleetsim wrote it, or None if it is.

    Every file but the manifest must be listed in it, be a plain file (not a link), and have the
    size (where the manifest records sizes) and the sha256 it records.
    """
    manifest = path / MANIFEST
    if manifest.is_symlink() or not manifest.is_file():
        return "it has no fleetsim manifest.json"
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
        listed = data["files_sha256"]
        sizes = data.get("files_bytes") or {}
        data["fleetsim_version"]  # noqa: B018 - present in every fleetsim manifest
        if not isinstance(listed, dict) or not isinstance(sizes, dict):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError):
        return "its manifest.json is not a fleetsim manifest"
    for rel in _files_of(path):
        if rel == MANIFEST:
            continue
        if rel not in listed:
            return f"it holds files its manifest does not list ({rel})"
        full = path / rel
        if full.is_symlink() or not full.is_file():
            return f"{rel} is not a plain file"
        if rel in sizes and full.stat().st_size != sizes[rel]:
            return f"{rel} differs from its manifest (size)"
        if sha256_file(full) != listed[rel]:
            return f"{rel} differs from its manifest (sha256)"
    return None


def manifest_text(data: dict) -> str:
    """``manifest.json`` as fleetsim writes it (commit and :func:`record_files` alike)."""
    return json.dumps(data, indent=2, default=str) + "\n"


def record_files(run_dir: Path, paths) -> None:
    """Enter ``paths`` (files inside ``run_dir``) with their sha256 and size in the run folder's
    manifest, replacing it atomically; a folder without a fleetsim manifest is left as it is."""
    run_dir = Path(run_dir)
    manifest = run_dir / MANIFEST
    if manifest.is_symlink() or not manifest.is_file():
        return
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
        files, sizes = data["files_sha256"], data.setdefault("files_bytes", {})
    except (OSError, ValueError, KeyError, TypeError):
        return
    for p in paths:
        rel = str(Path(p).relative_to(run_dir))
        files[rel], sizes[rel] = sha256_file(Path(p)), Path(p).stat().st_size
    tmp = manifest.with_name(f".{MANIFEST}.{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        tmp.write_text(manifest_text(data), encoding="utf-8")
        os.replace(tmp, manifest)
    finally:
        tmp.unlink(missing_ok=True)


def check_target(out_dir: Path, force: bool, protect=()) -> None:
    """Refuse a target that is not ours to write: see the module docstring.

    ``protect`` are paths (the scenario file, its tables) that must not lie inside the target.
    """
    out = Path(out_dir)
    resolved = out.resolve()
    for keep, what in [(Path.cwd().resolve(), "the working folder"),
                       *((Path(p).resolve(), f"{Path(p).name}") for p in protect)]:
        if resolved == keep or resolved in keep.parents:
            raise FleetsimInputError(f"--out: {out} holds {what}; give a folder of its own for "
                                     "the run")
    if not (out.exists() or out.is_symlink()):
        return
    if not out.is_dir() or out.is_symlink():
        raise FleetsimInputError(f"--out: {out} exists and is not a folder")
    if not force:
        raise FleetsimInputError(f"--out: {out} exists; pass --force to replace it")
    reason = not_a_run_folder(out)
    if reason:
        raise FleetsimInputError(f"--out: {out} is not a fleetsim run folder ({reason}); "
                                 "--force replaces only run folders, so nothing was touched")


def make_parents(folder: Path, key: str = "--out") -> list[Path]:
    """``mkdir -p`` with one-line errors; returns the folders it created (deepest last)."""
    missing = []
    p = folder
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    for d in reversed(missing):
        try:
            d.mkdir()
        except FileExistsError:
            if not d.is_dir():
                raise FleetsimInputError(f"{key}: {d} exists and is not a folder") from None
        except NotADirectoryError:
            raise FleetsimInputError(f"{key}: {_first_file(d)} is a file, not a folder") from None
        except OSError as exc:
            raise FleetsimInputError(f"{key}: cannot create {d}: {exc.strerror}") from None
    if not folder.is_dir():
        raise FleetsimInputError(f"{key}: {_first_file(folder)} is a file, not a folder")
    return list(reversed(missing))


def _first_file(path: Path) -> Path:
    for p in [*reversed(path.parents), path]:
        if p.exists() and not p.is_dir():
            return p
    return path


def remove_empty(folders: list[Path]) -> None:
    """Remove folders this run created, deepest first, if they are still empty."""
    for d in reversed(folders):
        with contextlib.suppress(OSError):
            d.rmdir()


def process_gone(pid: int, start_time: int | None = None) -> bool:
    """True if no live process has this PID (a zombie counts as gone), or the process that has
    it started at another time than ``start_time`` (the PID was reused)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    if state in ("Z", "X"):
        return True
    return start_time is not None and process_start_time(pid) not in (None, start_time)


def _read_marker(folder: Path, out: Path, pid: int, token: str) -> dict | None:
    """The marker of a leftover folder if it proves fleetsim made it for ``out``, else None."""
    marker = folder / MARKER
    try:
        if folder.is_symlink() or not folder.is_dir() or marker.is_symlink():
            return None
        data = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or (data.get("target"), data.get("pid"), data.get("token")) != (
            str(_absolute(out)), pid, token):
        return None
    return data


def _absolute(out: Path) -> Path:
    """The target with its parent resolved (the target itself may not exist yet)."""
    return Path(out).parent.resolve() / Path(out).name


def _order(folder: Path) -> tuple[int, str]:
    """When this process marked its own partial ``folder``, and its token (the tie-break)."""
    try:
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
        return int(data["created_ns"]), str(data["token"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0, ""


def _started_first(mine: tuple[int, str], other: tuple[int, str]) -> bool:
    return mine < other


def _lock_folder(folder: Path) -> int | None:
    """An fd holding an exclusive ``flock`` on ``folder`` (no links followed), or None if another
    process holds it."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def sweep_leftovers(out: Path, mine: Path | None = None) -> list[Path]:
    """Remove the partial folders of dead runs into ``out``; put back an interrupted replace.

    Only folders that fleetsim can prove it made for this target are touched (module docstring).
    An ``.old-`` folder is an earlier run folder moved aside by the fallback replace (where
    ``RENAME_EXCHANGE`` is unsupported): it is renamed back if the target is missing.
    Raises :class:`FleetsimInputError` if a live run is writing this target.
    """
    out = Path(out)
    pattern = _leftover_pattern(out.name)
    removed = []
    try:
        entries = sorted(out.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = pattern.match(entry.name)
        if not m or (mine is not None and entry.name == mine.name):
            continue
        pid = int(m["pid"])
        data = _read_marker(entry, out, pid, m["token"])
        if data is None:
            continue
        if m["kind"] == "old":
            if pid == os.getpid() or not process_gone(pid, data.get("start_time")):
                continue
            if not (out.exists() or out.is_symlink()):
                with contextlib.suppress(OSError):
                    entry.rename(out)
                    (out / MARKER).unlink()
                continue
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
            continue
        try:
            fd = _lock_folder(entry)
        except OSError:
            continue
        if fd is None:  # its run is alive (this process's own partial is handled by its writer)
            if mine is not None and _started_first(_order(mine), (
                    data.get("created_ns", 0), m["token"])):
                # Of two runs started together the first-marked one goes on (the other refuses
                # when it sees it), so two live runs never both refuse; a run that went on
                # beside a younger one still meets it at the commit, which never overwrites.
                continue
            raise FleetsimInputError(f"--out: {out} is being written by another run "
                                     f"(pid {pid})")
        try:
            shutil.rmtree(entry, ignore_errors=True)
        finally:
            os.close(fd)
        removed.append(entry)
    return removed


class PartialFolder:
    """The folder a run writes into, beside its target, locked and marked as fleetsim's own.

    Created, locked (``flock`` on the folder itself) and marked before anything is written in
    it; then any other partial of the same target is checked: a live one marked before this one
    refuses this run (of two runs started together exactly the first-marked goes on, or both
    do and the commit, which never overwrites, refuses the second), a dead one is removed.
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        token = uuid.uuid4().hex[:8]
        self.path = self.out.parent / f".{self.out.name}.partial-{os.getpid()}-{token}"
        self.path.mkdir(mode=0o755)
        try:
            self.fd = _lock_folder(self.path)
            _write_marker(self.path, self.out, token)
            sweep_leftovers(self.out, mine=self.path)
        except BaseException:
            self.remove()
            raise

    def unmark(self) -> None:
        """Remove the marker: the folder is about to become the run folder."""
        (self.path / MARKER).unlink(missing_ok=True)

    def remove(self) -> bool:
        """Remove the folder (if still here) and drop the lock; True if nothing is left."""
        shutil.rmtree(self.path, ignore_errors=True)
        self.release()
        return not (self.path.exists() or self.path.is_symlink())

    def release(self) -> None:
        fd, self.fd = getattr(self, "fd", None), None
        if fd is not None:
            os.close(fd)


def _write_marker(folder: Path, out: Path, token: str) -> None:
    """The marker of a folder this process named ``.NAME.KIND-<its pid>-<token>``."""
    (folder / MARKER).write_text(json.dumps({
        "fleetsim": "partial run folder", "target": str(_absolute(out)), "pid": os.getpid(),
        "start_time": process_start_time(), "token": token,
        "created_ns": time.time_ns()}) + "\n", encoding="utf-8")


def _renameat2(src: Path, dst: Path, flags: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    fn = getattr(libc, "renameat2", None)
    if fn is None:
        raise OSError(errno.ENOSYS, "renameat2 is not available")
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err), str(dst))


def note_left(exc: BaseException, left: Path | None) -> None:
    """Record on the exception being unwound the partial folder that could not be removed, so the
    command's last line says so instead of claiming it was removed."""
    if left is not None:
        exc.fleetsim_left = left


#: The signals a run unwinds on (Ctrl-C, and SIGTERM through the command's handler).
HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def hold_signals(deliver: bool = True):
    """Let no SIGINT or SIGTERM interrupt the block: while it runs, each is only noted.

    With ``deliver`` the first one noted is delivered once the block is done (the folder swap:
    it ends in one piece, then the run unwinds); without, they are dropped (cleanup: once it has
    started, further signals are ignored until it is done). Python runs signal handlers in the
    main thread whatever thread the kernel hands the signal to, so replacing the handlers holds
    them for every thread; outside the main thread handlers cannot be set and nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []
    previous = {s: signal.getsignal(s) for s in HELD_SIGNALS}
    for s in HELD_SIGNALS:
        signal.signal(s, lambda signum, frame: noted.append(signum))
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        if deliver and noted:
            handler = previous.get(noted[0])
            if callable(handler):
                handler(noted[0], None)
            elif handler != signal.SIG_IGN:
                os.kill(os.getpid(), noted[0])


def move_into_place(tmp: Path, out: Path, force: bool) -> None:
    """Rename the finished ``tmp`` folder to ``out`` (see the module docstring)."""
    with hold_signals():
        if out.exists() or out.is_symlink():
            check_target(out, force)  # it appeared, or changed, while the run was writing
            try:
                _renameat2(tmp, out, _RENAME_EXCHANGE)
            except OSError as exc:
                if exc.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
                    raise
                token = uuid.uuid4().hex[:8]
                old = out.parent / f".{out.name}.old-{os.getpid()}-{token}"
                out.rename(old)
                _write_marker(old, out, token)
                tmp.rename(out)
                shutil.rmtree(old, ignore_errors=True)
                return
            shutil.rmtree(tmp, ignore_errors=True)  # tmp now holds the old folder
            return
        try:
            _renameat2(tmp, out, _RENAME_NOREPLACE)
        except OSError as exc:
            if exc.errno == errno.EEXIST:
                raise FleetsimInputError(f"--out: {out} exists (it appeared while this run was "
                                         "writing); nothing was replaced") from None
            if exc.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
                raise
            if out.exists():
                raise FleetsimInputError(f"--out: {out} exists (it appeared while this run "
                                         "was writing); nothing was replaced") from None
            tmp.rename(out)
