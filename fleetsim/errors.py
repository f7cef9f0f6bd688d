"""The one exception users see for bad input, and the argument checks that raise it."""

from __future__ import annotations

import warnings

import numpy as np


class FleetsimInputError(ValueError):
    """Bad input: a scenario key, a table cell or a function argument out of its allowed range.

    The message is one line that names the key (or argument) and what is allowed; the CLI prints it
    and exits with status 2, without a traceback.
    """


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
