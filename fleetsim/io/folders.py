"""Safe run folders: what may be replaced, who is writing where, and the atomic final rename.

The rules (README, "Bad input never costs you data"):

* ``--force`` replaces only a fleetsim run folder: one with fleetsim's ``manifest.json`` that lists
  every file in it. A folder holding the working directory or the scenario file is never a target.
* One run at a time per target: an advisory ``flock`` on ``.<name>.lock`` beside the target.
  The kernel drops it when the process dies, even by SIGKILL, so a lock is never stale.
* The finished folder is moved into place with ``renameat2``: ``RENAME_NOREPLACE`` when the
  target is new (a folder that appeared meanwhile is never replaced), ``RENAME_EXCHANGE`` when an
  old run folder is replaced (the target is always either the old complete folder or the new one).
* Partial folders are named ``.<name>.partial-<pid>-<hex>``; a run removes those in its parent
  whose process is gone (after SIGKILL nothing else could).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import os
import re
import shutil
import signal
import uuid
from pathlib import Path

from fleetsim.errors import FleetsimInputError

MANIFEST = "manifest.json"
_LEFTOVER = re.compile(r"^\.(?P<name>.+)\.(?P<kind>partial|old)-(?P<pid>\d+)(?:-[0-9a-f]{8})?$")
_RENAME_NOREPLACE, _RENAME_EXCHANGE = 1, 2
_AT_FDCWD = -100


def not_a_run_folder(path: Path) -> str | None:
    """Why ``path`` is not a complete fleetsim run folder, or None if it is one."""
    manifest = path / MANIFEST
    if not manifest.is_file():
        return "it has no fleetsim manifest.json"
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
        listed = set(data["files_sha256"])
        data["fleetsim_version"]  # noqa: B018 - present in every fleetsim manifest
    except (OSError, ValueError, KeyError, TypeError):
        return "its manifest.json is not a fleetsim manifest"
    for root, dirs, files in os.walk(path):
        for name in files + [d for d in dirs if os.path.islink(os.path.join(root, d))]:
            rel = os.path.relpath(os.path.join(root, name), path)
            if rel != MANIFEST and rel not in listed:
                return f"it holds files its manifest does not list ({rel})"
    return None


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


def process_gone(pid: int) -> bool:
    """True if no live process has this PID (a zombie counts as gone)."""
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
    return state in ("Z", "X")


def sweep_leftovers(parent: Path) -> list[Path]:
    """Remove partial folders of dead runs in ``parent``; put back an interrupted replace.

    An ``.old-`` folder is an earlier run folder moved aside by the fallback replace (where
    ``RENAME_EXCHANGE`` is unsupported): it is renamed back if its target is missing.
    """
    removed = []
    try:
        entries = list(parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = _LEFTOVER.match(entry.name)
        if not m or int(m["pid"]) == os.getpid() or not process_gone(int(m["pid"])):
            continue
        target = parent / m["name"]
        if m["kind"] == "old" and not target.exists():
            with contextlib.suppress(OSError):
                entry.rename(target)
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


def partial_name(out: Path, kind: str = "partial") -> Path:
    return out.parent / f".{out.name}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


class TargetLock:
    """An exclusive, non-blocking ``flock`` on ``.<name>.lock`` beside the target."""

    def __init__(self, out: Path):
        self.path = out.parent / f".{out.name}.lock"
        self.fd: int | None = None
        while True:
            fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
                os.close(fd)
                raise FleetsimInputError(f"--out: {out} is being written by another run"
                                         f"{f' (pid {holder})' if holder else ''}") from None
            # The file may have been unlinked by its last holder between open and flock.
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self.fd = fd

    def release(self) -> None:
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        os.close(self.fd)
        self.fd = None


def _renameat2(src: Path, dst: Path, flags: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    fn = getattr(libc, "renameat2", None)
    if fn is None:
        raise OSError(errno.ENOSYS, "renameat2 is not available")
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err), str(dst))


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT and SIGTERM while the folder is swapped, so it ends in one piece."""
    held = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    except (ValueError, OSError):  # not the main thread, or no signal masks here
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def move_into_place(tmp: Path, out: Path, force: bool) -> None:
    """Rename the finished ``tmp`` folder to ``out`` (see the module docstring)."""
    with signals_held():
        if out.exists() or out.is_symlink():
            check_target(out, force)  # it appeared, or changed, while the run was writing
            try:
                _renameat2(tmp, out, _RENAME_EXCHANGE)
            except OSError as exc:
                if exc.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
                    raise
                old = partial_name(out, "old")
                out.rename(old)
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
