"""Safe run folders: what may be replaced, who is writing where, and the atomic final rename.

The rules (README, "Bad input never costs you data"):

* ``--force`` replaces only a fleetsim run folder exactly as fleetsim wrote it
  (:func:`not_a_run_folder`): only names fleetsim writes, no extra file or folder, every file
  of the size and sha256 its ``manifest.json`` records, and that manifest sealed with the
  sha256 of its own text. A folder holding the working directory or the scenario file is never
  a target. ``fleetsim plot`` replaces a run folder by the same rules (:mod:`fleetsim.io.writer`).
* A run writes into ``.<name>.partial-<pid>-<hex8>`` beside the target (a long name shortened
  to fit, :func:`leftover_stem`). The first thing it does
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
  The marker goes with the folder and is removed last, after the replaced folder: a SIGKILL at
  any instant leaves something the next run into the target can prove is its own
  (:func:`finish_commit`).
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


#: The longest file name the kernel takes (NAME_MAX on Linux and macOS), in bytes.
NAME_MAX = 255
#: What a leftover's name adds to its target's: ``.``, ``.partial-``, a pid of up to 10 digits,
#: ``-`` and an 8-digit token.
_LEFTOVER_EXTRA = len(".") + len(".partial-") + 10 + 1 + 8


def leftover_stem(name: str) -> str:
    """The part of a leftover folder's name that names its target: the target's own name, or,
    where the whole would pass :data:`NAME_MAX` bytes, its first characters and ``~`` and eight
    hex digits of its sha256 (the marker inside still names the whole target)."""
    if len(os.fsencode(name)) + _LEFTOVER_EXTRA <= NAME_MAX:
        return name
    digest = hashlib.sha256(os.fsencode(name)).hexdigest()[:8]
    keep = NAME_MAX - _LEFTOVER_EXTRA - 9
    head = os.fsencode(name)[:keep].decode("utf-8", errors="ignore")
    return f"{head}~{digest}"


def leftover_name(out: Path, kind: str, pid: int, token: str) -> str:
    return f".{leftover_stem(Path(out).name)}.{kind}-{pid}-{token}"


def _leftover_pattern(name: str) -> re.Pattern:
    return re.compile(rf"^\.{re.escape(leftover_stem(name))}\.(?P<kind>partial|old)-(?P<pid>\d+)"
                      r"-(?P<token>[0-9a-f]{8})\Z")


def checkpoint(name: str) -> None:
    """A point of the commit where a test may deliver a signal, deterministically: the
    environment's ``FLEETSIM_TEST_SIGNAL_AT`` names the point and ``FLEETSIM_TEST_SIGNAL`` the
    signal (``KILL``, ``INT`` or ``TERM``; default ``KILL``). Does nothing otherwise."""
    if os.environ.get("FLEETSIM_TEST_SIGNAL_AT") == name:
        signum = getattr(signal, "SIG" + os.environ.get("FLEETSIM_TEST_SIGNAL", "KILL"))
        os.kill(os.getpid(), signum)
        if signum != signal.SIGKILL:
            time.sleep(0.05)  # let the handler run here, as a real signal would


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


#: A name fleetsim gives a file or folder of its output, each part of its path: lower-case
#: letters, digits, ``_``, ``-``, ``=`` and ``.``; a file ends in one of :data:`FILE_SUFFIXES`.
_NAME = re.compile(r"^[a-z0-9][a-z0-9_=.\-]*\Z")
#: The suffixes of the files fleetsim writes.
FILE_SUFFIXES = (".parquet", ".csv", ".png", ".pdf", ".svg", ".json")
#: The manifest's own seal: the sha256 of its text without this key (:func:`sealed_manifest`).
SEAL = "manifest_sha256"


def sealed_manifest(data: dict) -> str:
    """``manifest.json``'s text as fleetsim writes it: ``data`` and, last, :data:`SEAL`, the
    sha256 of the text without it. A manifest edited by hand, or written by anyone else, does
    not carry the seal of its own text, so ``--force`` refuses its folder."""
    data = {k: v for k, v in data.items() if k != SEAL}
    digest = hashlib.sha256(manifest_text(data).encode("utf-8")).hexdigest()
    return manifest_text({**data, SEAL: digest})


def _sealed(text: str, data: dict) -> bool:
    """True if ``text`` (parsed as ``data``) is exactly what :func:`sealed_manifest` writes."""
    return bool(data.get(SEAL)) and text == sealed_manifest(data)


def _tree(path: Path):
    """(folders, other entries) of a tree, relative, without following any link."""
    folders, entries = [], []
    for root, dirs, files in os.walk(path):
        for name in sorted(dirs):
            rel = os.path.relpath(os.path.join(root, name), path)
            (entries if os.path.islink(os.path.join(root, name)) else folders).append(rel)
        entries.extend(os.path.relpath(os.path.join(root, n), path) for n in sorted(files))
    return folders, entries


def not_a_run_folder(path: Path) -> str | None:
    """Why ``path`` is not a folder exactly as fleetsim wrote it, or None if it is.

    Exactly: every entry is a plain file or folder (no link, pipe or device) with a name
    fleetsim gives (:data:`_NAME`, :data:`FILE_SUFFIXES`); every file is listed in the manifest
    with its size and sha256, and every listed file is there; every folder holds a listed file
    (no empty or extra folder); and the manifest carries its own seal (:func:`sealed_manifest`).
    The reason names the first thing that differs.
    """
    manifest = path / MANIFEST
    if manifest.is_symlink() or not manifest.is_file():
        return "it has no fleetsim manifest.json"
    try:
        text = manifest.read_text(encoding="utf-8")
        data = json.loads(text)
        listed, sizes = data["files_sha256"], data.get("files_bytes") or {}
        if not isinstance(listed, dict) or not isinstance(sizes, dict):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError):
        return "its manifest.json is not a fleetsim manifest"
    folders, entries = _tree(path)
    for rel in entries:
        full = path / rel
        if rel == MANIFEST:
            continue
        if rel not in listed:
            return f"it holds files its manifest does not list ({rel})"
        if full.is_symlink() or not full.is_file():
            return f"{rel} is not a plain file"
        if not _fleetsim_name(rel):
            return f"{rel} is not a name fleetsim writes"
        if rel not in sizes or full.stat().st_size != sizes[rel]:
            return f"{rel} differs from its manifest (size)"
        if sha256_file(full) != listed[rel]:
            return f"{rel} differs from its manifest (sha256)"
    present = set(entries)
    for rel in listed:
        if rel not in present:
            return f"{rel}, listed in its manifest, is missing"
    holding = {str(parent) for rel in listed for parent in Path(rel).parents}
    for rel in folders:
        if rel not in holding:
            return f"it holds a folder fleetsim did not write ({rel})"
    # Last, so that a forged manifest is named by the file it lies about (the manifest read
    # above, once: not read again).
    if "fleetsim_version" not in data or not _sealed(text, data):
        return "its manifest.json is not as fleetsim wrote it"
    return None


def _fleetsim_name(rel: str) -> bool:
    parts = Path(rel).parts
    return all(_NAME.match(p) for p in parts) and parts[-1].endswith(FILE_SUFFIXES)


def manifest_text(data: dict) -> str:
    """JSON as fleetsim writes its manifests (:func:`sealed_manifest` seals it)."""
    return json.dumps(data, indent=2, default=str) + "\n"


def check_target(out_dir: Path, force: bool, protect=(), key: str = "--out") -> None:
    """Refuse a target that is not ours to write: see the module docstring.

    ``protect`` are paths (the scenario file, its tables) that must not lie inside the target;
    ``key`` is how the messages name the folder (the option or argument that gave it). A
    commit that was interrupted in this target is finished first (:func:`finish_commit`).
    """
    out = Path(out_dir)
    if not check_place(out, protect, key):
        return
    if not force:
        raise FleetsimInputError(f"{key}: {out} exists; pass --force to replace it")
    reason = not_a_run_folder(out)
    if reason:
        raise FleetsimInputError(f"{key}: {out} is not a fleetsim run folder ({reason}); "
                                 "--force replaces only run folders, so nothing was touched")


def check_place(out: Path, protect=(), key: str = "--out") -> bool:
    """Refuse a target that holds the working folder or a ``protect`` path, or that is not a
    folder; finish a commit interrupted there (:func:`finish_commit`). True if it exists."""
    resolved = out.resolve()
    for keep, what in [(Path.cwd().resolve(), "the working folder"),
                       *((Path(p).resolve(), f"{Path(p).name}") for p in protect)]:
        if resolved == keep or resolved in keep.parents:
            raise FleetsimInputError(f"{key}: {out} holds {what}; give a folder of its own for "
                                     "the run")
    if not (out.exists() or out.is_symlink()):
        return False
    if not out.is_dir() or out.is_symlink():
        raise FleetsimInputError(f"{key}: {out} exists and is not a folder")
    finish_commit(out, key)
    return True


def finish_commit(out: Path, key: str = "--out") -> None:
    """Finish the commit of a run killed between its rename and its last step.

    Such a folder still holds its partial's marker (:data:`MARKER`, naming ``out``), and, where
    it replaced an earlier run folder, that folder (or what its removal left) is beside it under
    the exact name the marker gives, the partial's. With no live process holding the folder's
    lock, that folder is removed and then the marker: what is left is the complete run.
    Raises :class:`FleetsimInputError` while the committing run is alive.
    """
    marker = out / MARKER
    if marker.is_symlink() or not marker.is_file():
        return
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
        pid, token = int(data["pid"]), str(data["token"])
    except (OSError, ValueError, KeyError, TypeError):
        return
    if data.get("target") != str(_absolute(out)):
        return
    try:
        fd = _lock_folder(out)
    except OSError:
        return
    if fd is None:
        raise FleetsimInputError(f"{key}: {out} is being written by another run (pid {pid})")
    try:
        old = out.parent / leftover_name(out, "partial", pid, token)
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        if not old.exists():
            marker.unlink(missing_ok=True)
    finally:
        os.close(fd)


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


def sweep_leftovers(out: Path, mine: Path | None = None, key: str = "--out") -> list[Path]:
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
            raise FleetsimInputError(f"{key}: {out} is being written by another run "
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
    it, with SIGINT and SIGTERM held until it is (a signal then removes it whole); then any
    other partial of the same target is checked: a live one marked before this one refuses
    this run (of two runs started together exactly the first-marked goes on, or both do and
    the commit, which never overwrites, refuses the second), a dead one is removed.
    """

    def __init__(self, out: Path, key: str = "--out"):
        self.out = Path(out)
        self.fd = None
        token = uuid.uuid4().hex[:8]
        self.token = token
        self.path = self.out.parent / leftover_name(self.out, "partial", os.getpid(), token)
        made = False
        try:
            with hold_signals():
                self.path.mkdir(mode=0o755)
                made = True
                checkpoint("partial-made")
                self.fd = _lock_folder(self.path)
                _write_marker(self.path, self.out, token)
            sweep_leftovers(self.out, mine=self.path, key=key)
        except BaseException:
            if made:
                self.remove()
            raise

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
    """Record on the exception being unwound what became of the partial folder: removed, or the
    folder that could not be removed, so the command's last line says what is on disk."""
    if left is not None:
        exc.fleetsim_left = left
    else:
        exc.fleetsim_removed = True


#: The signals a run unwinds on (Ctrl-C, and SIGTERM through the command's handler).
HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def hold_signals(deliver: bool = True):
    """Let no SIGINT or SIGTERM interrupt the block: while it runs, each is only noted.

    Yields the list of signals noted. With ``deliver`` the first one noted is delivered once the
    block is done (the folder swap: it ends in one piece, then the run unwinds); without, they
    are dropped (cleanup: once it has started, further signals are ignored until it is done),
    or left to the caller, which reads the list. Python runs signal handlers in the main
    thread whatever thread the kernel hands the signal to, so replacing the handlers holds them
    for every thread; outside the main thread handlers cannot be set and nothing changes.
    """
    noted: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield noted
        return
    previous = {s: signal.getsignal(s) for s in HELD_SIGNALS}
    for s in HELD_SIGNALS:
        signal.signal(s, lambda signum, frame: noted.append(signum))
    try:
        yield noted
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        if deliver and noted:
            deliver_signal(noted[0], previous.get(noted[0]))


def deliver_signal(signum: int, handler=None) -> None:
    """Deliver a signal that was held: to ``handler`` (the one in force before it was held),
    else to the process."""
    handler = signal.getsignal(signum) if handler is None else handler
    if callable(handler):
        handler(signum, None)
    elif handler != signal.SIG_IGN:
        os.kill(os.getpid(), signum)


def move_into_place(tmp: Path, out: Path, force: bool, key: str = "--out",
                    expect_manifest: bytes | None = None) -> list[int]:
    """Rename the finished ``tmp`` folder to ``out`` (see the module docstring), with SIGINT and
    SIGTERM held until it is in place and whatever it replaced is gone; returns the signals
    that came meanwhile (the caller ends as they ask, saying the folder is complete).

    ``tmp`` keeps its marker through the rename: a SIGKILL at any instant leaves either a
    marked partial beside the target or a target holding the marker, and the next run into
    the target (:func:`sweep_leftovers`, :func:`finish_commit`) finishes or removes it.
    ``expect_manifest`` is the replaced folder's manifest as it was when the caller read it:
    it must not have changed since (``fleetsim plot`` replaces the folder it read).
    """
    with hold_signals(deliver=False) as noted:
        if out.exists() or out.is_symlink():
            check_target(out, force, key=key)  # it appeared, or changed, while this wrote
            if expect_manifest is not None and _manifest_bytes(out) != expect_manifest:
                raise FleetsimInputError(f"{key}: {out} changed while fleetsim wrote its new "
                                         "version; nothing was replaced")
            checkpoint("before-rename")
            try:
                _renameat2(tmp, out, _RENAME_EXCHANGE)
            except OSError as exc:
                if exc.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
                    raise
                _replace_by_two_renames(tmp, out, key)
                return noted
            checkpoint("after-rename")
            _remove_replaced(tmp, key)  # tmp now holds the old folder
        else:
            checkpoint("before-rename")
            try:
                _renameat2(tmp, out, _RENAME_NOREPLACE)
            except OSError as exc:
                if exc.errno == errno.EEXIST:
                    raise FleetsimInputError(f"{key}: {out} exists (it appeared while this "
                                             "run was writing); nothing was replaced") from None
                if exc.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
                    raise
                if out.exists():
                    raise FleetsimInputError(f"{key}: {out} exists (it appeared while this run "
                                             "was writing); nothing was replaced") from None
                tmp.rename(out)
            checkpoint("after-rename")
        (out / MARKER).unlink(missing_ok=True)
    return noted


def _manifest_bytes(folder: Path) -> bytes | None:
    try:
        return (folder / MANIFEST).read_bytes()
    except OSError:
        return None


def _replace_by_two_renames(tmp: Path, out: Path, key: str) -> None:
    """Where ``RENAME_EXCHANGE`` is unsupported: the old folder aside (marked), the new one in."""
    token = uuid.uuid4().hex[:8]
    old = out.parent / leftover_name(out, "old", os.getpid(), token)
    out.rename(old)
    _write_marker(old, out, token)
    tmp.rename(out)
    _remove_replaced(old, key)
    (out / MARKER).unlink(missing_ok=True)


def _remove_replaced(old: Path, key: str) -> None:
    """Remove the folder a commit replaced; one that cannot be removed whole is named in a
    warning (it is the earlier run, beside the new one)."""
    shutil.rmtree(old, ignore_errors=True)
    checkpoint("after-old-removed")
    if old.exists() or old.is_symlink():
        from fleetsim.errors import warn

        warn(f"{key}: the run folder it replaced could not be removed whole; what is left of it "
             f"is in {old}")
