"""The MOVES export: ``cumtvvcoeffs.csv``, one row per group, in cumTVVCoeffs terms.

MOVES stores the cumulative TVV equation as an expression string (column ``tvvEquation``) beside
``backPurgeFactor``, ``averageCanisterCapacity``, ``tankSize`` and ``tankFillFraction``. fleetsim
writes the fitted hyperbola in that form, with the six numbers in their own columns too.
The expression's variable is ``X``, the cumulative equivalent tank vapor generated [g]; it
evaluates to cumulative TVV [g]. :func:`parse_expression` reads one back.
"""

from __future__ import annotations

import ast
import csv
import math
import re
from pathlib import Path

import numpy as np

from fleetsim.moves.tables import CUMTVVCOEFFS_COLUMNS
from fleetsim.physics.hyperbola import Hyperbola

FILE_NAME = "cumtvvcoeffs.csv"
#: (column, unit, meaning) — the CSV's columns, in order (docs/outputs.md lists them).
COLUMNS = (
    ("group", "-", "fleet group name"),
    ("tvvEquation", "-", "MOVES expression of cumulative TVV [g] in X = cumulative TVG [g]"),
    ("A", "1", "hyperbola coefficient A"), ("B", "1", "hyperbola coefficient B"),
    ("C", "1", "hyperbola coefficient C"), ("D", "1", "hyperbola coefficient D"),
    ("E", "1", "hyperbola coefficient E"), ("F", "1", "hyperbola coefficient F"),
    ("slope", "g/g", "asymptotic slope of the hyperbola"),
    ("averageCanisterCapacity", "g", "weighted mean theoretical canister capacity K̄"),
    ("tankSize", "gal", "weighted mean tank size (empty when only headspace was given)"),
    ("tankFillFraction", "-", "weighted mean fill fraction (empty when unknown)"),
    ("headspace_gal", "gal", "weighted mean headspace"),
    ("backPurgeFactor", "-", "weighted mean backpurge fraction per diurnal"),
    ("fit_points", "-", "curve the hyperbola was fitted to (weighted or normalized)"),
    ("rmse_g", "g", "fit RMSE on those points"),
)


def expression(h: Hyperbola, x: str = "X") -> str:
    """The hyperbola as a MOVES expression string in ``x`` (MariaDB: ``greatest``, ``sqrt``,
    ``power``; never ``^``, which is XOR in MySQL)."""
    a, b, c, d, e, f = (repr(float(v)) for v in h.coefficients)
    return (f"greatest(0,(-({b}*{x}+{e})+sqrt(greatest(0,power({b}*{x}+{e},2)"
            f"-4*{c}*({a}*power({x},2)+{d}*{x}+{f}))))/(2*{c}))")


_NUM = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
_EXPRESSION = re.compile(
    r"greatest\(0,\(-\({n}\*X\+{n}\)\+sqrt\(greatest\(0,power\({n}\*X\+{n},2\)"
    r"-4\*{n}\*\({n}\*power\(X,2\)\+{n}\*X\+{n}\)\)\)\)/\(2\*{n}\)\)$".replace("{n}", _NUM))


def parse_expression(text: str) -> Hyperbola:
    """Read the six coefficients back from :func:`expression`'s output (ValueError otherwise)."""
    m = _EXPRESSION.match(text.strip())
    if m is None:
        raise ValueError(f"not a fleetsim cumulative TVV expression: {text[:60]!r}")
    b, e, b2, e2, c, a, d, f, c2 = (float(v) for v in m.groups())
    if (b, e, c) != (b2, e2, c2):
        raise ValueError("inconsistent coefficients in the expression")
    return Hyperbola(a, b, c, d, e, f)


def evaluate_expression(text: str, x: float, name: str = "X") -> float:
    """Evaluate a MOVES expression string at ``name = x`` with a tiny, safe evaluator."""
    tree = ast.parse(text.replace("power", "pow"), mode="eval")
    funcs = {"greatest": max, "pow": math.pow, "sqrt": math.sqrt}

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == name:
            return float(x)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -ev(node.operand)
        if isinstance(node, ast.BinOp):
            ops = {ast.Add: float.__add__, ast.Sub: float.__sub__, ast.Mult: float.__mul__,
                   ast.Div: float.__truediv__}
            return ops[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            return funcs[node.func.id](*[ev(a) for a in node.args])
        raise ValueError(f"unsupported expression element {ast.dump(node)}")

    return ev(tree)


def csv_cell(value) -> str:
    """One CSV cell: numbers as plain shortest round-trip decimals (``repr(float)``, never a
    NumPy scalar's ``np.float64(…)``), NaN as an empty cell, text as it is."""
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return "" if math.isnan(value) else repr(float(value))
    return str(value)


def write_csv(path: Path, rows: list[dict], columns: list[str] | None = None) -> None:
    """Write rows of :data:`COLUMNS` (default); a :class:`Hyperbola` in ``tvvEquation`` is
    written as its MOVES expression."""
    with Path(path).open("w", newline="") as f:
        # LF line ends: MariaDB's LOAD DATA splits lines at \n and keeps a \r in the last cell.
        w = csv.DictWriter(f, fieldnames=columns or [c[0] for c in COLUMNS], lineterminator="\n")
        w.writeheader()
        for r in rows:
            if isinstance(r.get("tvvEquation"), Hyperbola):
                r = {**r, "tvvEquation": expression(r["tvvEquation"])}
            w.writerow({k: csv_cell(v) for k, v in r.items()})


# ------------------------------------------------------------------------------------------------
# cumtvvcoeffs_moves.csv: MOVES' own cumTVVCoeffs schema, for a run with MOVES fleets.

MOVES_FILE_NAME = "cumtvvcoeffs_moves.csv"
#: MOVES5's cumTVVCoeffs columns, in order.
MOVES_COLUMNS = CUMTVVCOEFFS_COLUMNS
#: The variables of MOVES' expressions: cumulative equivalent TVG, and the day's TVG [g].
X_NAME, TVG_NAME = "Xn", "TVGdaily"


def leak_expression(share: float) -> str:
    """MOVES' leak term, k times the day's TVG, in the style of :func:`expression`."""
    return f"{float(share)!r}*{TVG_NAME}"


def write_moves_csv(path: Path, rows: list[dict]) -> None:
    """Write :func:`fleetsim.analysis.moves_coeffs.moves_rows`' rows: their ``tvvEquation`` (a
    :class:`Hyperbola`) and ``leakEquation`` (a leak share) as MOVES expressions."""
    rows = [{**r, "tvvEquation": expression(r["tvvEquation"], X_NAME),
             "leakEquation": leak_expression(r["leakEquation"])} for r in rows]
    write_csv(path, rows, list(MOVES_COLUMNS))


def read_moves_csv(path: Path):
    """The export read back: a DataFrame with one callable curve per row (``curve``)."""
    import pandas as pd

    table = pd.read_csv(path)
    table["curve"] = [parse_expression(e.replace(X_NAME, "X")) for e in table.tvvEquation]
    return table
