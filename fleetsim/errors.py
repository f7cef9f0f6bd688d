"""The one exception users see for bad input, and the argument checks that raise it."""

from __future__ import annotations

import errno
import os
import stat
import warnings
from pathlib import Path

import numpy as np


class FleetsimInputError(ValueError):
    """Bad input: a scenario key, a table cell or a function argument out of its allowed range.

    The message is one line that names the key (or argument) and what is allowed; the CLI prints it
    and exits with status 2, without a traceback.
    """


class FleetsimTypeError(FleetsimInputError, TypeError):
    """An argument of the Python API of the wrong type: the message names the argument and
    what it accepts. A :class:`TypeError` too, as Python's own would be."""


def check_type(name: str, value, types, accepts: str) -> None:
    """Refuse ``value`` for argument ``name`` unless it is one of ``types`` (bools are never
    numbers here), naming the argument and what it ``accepts``."""
    if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        ok = False
    else:
        ok = isinstance(value, types)
    if not ok:
        raise FleetsimTypeError(f"{name}: must be {accepts}, got {type(value).__name__} "
                                f"{value!r:.60}")


class FleetsimOutputError(OSError, FleetsimInputError):
    """The file system refused the output (read-only, full, no permission): one line naming
    ``--out`` and the file, exit status 2 like bad input. It is an :class:`OSError` too, so code
    that handles the file system's errors still catches it."""


class FleetsimWarning(UserWarning):
    """A valid but doubtful input; the CLI prints it as one line, once."""


def warn(message: str) -> None:
    """Issue a :class:`FleetsimWarning` (one line naming the key, shown once per message)."""
    warnings.warn(message, FleetsimWarning, stacklevel=3)


def as_numbers(name: str, value) -> np.ndarray:
    """``value`` as a float array, refusing text ("9" is not silently 9.0) and non-numbers."""
    arr = np.asarray(value)
    if arr.dtype.kind in "biuf":
        if arr.dtype.kind == "b" or (arr.ndim == 0 and isinstance(value, bool)):
            raise FleetsimInputError(f"{name}: must be a number, got {value!r}")
        return arr.astype(float, copy=False)
    if arr.dtype.kind == "O":
        items = arr.ravel().tolist()
        bad = [v for v in items
               if isinstance(v, bool) or not isinstance(v, int | float | np.number)]
        if not bad:
            return arr.astype(float)
        first = bad[0]
    else:
        first = arr.ravel()[0] if arr.size else value
        if isinstance(first, np.generic):
            first = first.item()
    raise FleetsimInputError(f"{name}: must be a number, got {first!r}")


def check_range(
    name: str,
    value,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> np.ndarray:
    """Return ``value`` as a float array after checking it is finite and inside the range.

    Raises
    ------
    FleetsimInputError
        Naming ``name``, the allowed range and the first offending value.
    """
    arr = as_numbers(name, value)
    bad = out_of_range(arr, low, high, low_open, high_open)
    if np.any(bad):
        first = arr[bad].flat[0] if arr.ndim else float(arr)
        raise FleetsimInputError(f"{name}: must be {describe_range(low, high, low_open, high_open)}"
                                 f", got {first:g}")
    return arr


def check_finite_sum(name: str, weights) -> None:
    """Refuse weights whose sum overflows (1e308 + 1e308): shares of an infinite total are 0 or
    NaN, and the error would surface later under another key."""
    with np.errstate(over="ignore"):
        total = float(np.sum(np.asarray(weights, dtype=float)))
    if not np.isfinite(total):
        raise FleetsimInputError(f"{name}: the weights must add up to a finite number (scale "
                                 f"them down: only their ratios count), got a sum of {total:g}")


def out_of_range(values, low=None, high=None, low_open=False, high_open=False) -> np.ndarray:
    """Mask of the values that are not finite or fall outside the range (the one range test)."""
    arr = np.asarray(values, dtype=float)
    bad = ~np.isfinite(arr)
    if low is not None:
        bad |= (arr <= low) if low_open else (arr < low)
    if high is not None:
        bad |= (arr >= high) if high_open else (arr > high)
    return bad


def describe_range(low=None, high=None, low_open=False, high_open=False) -> str:
    """Human wording of a numeric range, e.g. ``a finite number in [4, 16]``."""
    if low is not None and high is not None:
        return (f"a finite number in {'(' if low_open else '['}{low:g}, {high:g}"
                f"{')' if high_open else ']'}")
    if low is not None:
        return f"a finite number {'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"a finite number {'<' if high_open else '<='} {high:g}"
    return "a finite number"


def describe_cell(value) -> str:
    """A table cell as a message shows it: an empty cell (read as missing) is told apart from a
    cell that holds text such as ``NaN``."""
    if value is None or (isinstance(value, float) and np.isnan(value)) or value is pd_na():
        return "an empty cell"
    return repr(str(value))


def pd_na():
    """pandas' missing-value marker, if pandas is loaded (this module must not import it)."""
    import sys

    pandas = sys.modules.get("pandas")
    return getattr(pandas, "NA", None) if pandas is not None else None


#: Said after "file not found" for a path written in a scenario or sweep file.
RELATIVE_HINT = " (paths are relative to the scenario file)"


def one_line(text) -> str:
    """A path or message as one line: control characters (a newline in a file name) escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


def input_file(key: str, path, suffixes: tuple[str, ...] = (), *, written=None,
               hint: str = "") -> Path:
    """The path of a file the user gives, after checking that it is a readable regular file.

    Each way it can fail gets its own reason in one line naming ``key``: a file of another kind
    (by its name as written), missing, a link to nothing, a symlink loop, a folder, a named pipe,
    a device or a socket, unreadable. ``written`` is how the user wrote it (default: ``path``);
    ``hint`` follows "file not found".
    Returns the resolved path.
    """
    path = Path(path)
    shown = written if written is not None else str(path)
    shown = one_line(shown)
    if suffixes and path.suffix.lower() not in suffixes:
        raise FleetsimInputError(f"{key}: must be a {' or '.join(suffixes)} file, got {shown!r}")
    try:
        st = os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            why = "is a symlink loop"
        elif exc.errno == errno.ENOENT and os.path.islink(path):
            why = "is a link to a file that does not exist"
        elif exc.errno in (errno.ENOENT, errno.ENOTDIR):
            raise FleetsimInputError(f"{key}: file not found: {shown}{hint}") from None
        else:
            why = f"cannot read it: {exc.strerror}"
        raise FleetsimInputError(f"{key}: {shown}: {why}") from None
    kinds = [(stat.S_ISDIR, "is a folder, not a file"),
             (stat.S_ISFIFO, "is a named pipe (FIFO), not a file"),
             (stat.S_ISCHR, "is a device, not a file"), (stat.S_ISBLK, "is a device, not a file"),
             (stat.S_ISSOCK, "is a socket, not a file")]
    for test, why in kinds:
        if test(st.st_mode):
            raise FleetsimInputError(f"{key}: {shown}: {why}")
    if not os.access(path, os.R_OK):
        raise FleetsimInputError(f"{key}: {shown}: cannot read it: permission denied")
    return path.resolve()
