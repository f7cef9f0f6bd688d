"""Property: whatever a user types, fleetsim either runs or says one keyed line, exit 2, and
writes nothing. Hypothesis mutates a valid scenario and a valid vehicle table (drops, renames
and duplicates keys, wrong types, extreme numbers, NaN, ragged rows, text cells)."""

from __future__ import annotations

import copy
import json
import math
import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleetsim.cli import main

BASE = {
    "scenario": {"name": "mut", "seed": 3, "days": 1},
    "environment": {"diurnal": {"min_f": 65.0, "max_f": 95.0, "shape": "sine"}},
    "fuel": {"rvp_psi": 9.0, "ethanol_pct": 10.0},
    "canister": {"backpurge_fraction": 0.3, "initial_load_g": 0.0},
    "output": {"trace_vehicles": 2},
    "groups": [
        {"name": "s", "vehicles": 3, "tank_gal": {"dist": "normal", "mean": 15.0, "sd": 2.0,
                                                  "min": 5.0},
         "fill_fraction": 0.4, "canister_g": 90.0,
         "capacity_fraction": {"dist": "uniform", "low": 0.5, "high": 1.0}},
        {"name": "t", "table": "v.csv", "weight": 2.0},
    ],
}
TABLE = [["vehicle_id", "canister_g", "headspace_gal", "capacity_fraction"],
         ["A-1", "100", "10", "0.9"], ["A-2", "120", "8", "0.8"]]
ODD_VALUES = st.sampled_from([
    -1, 0, 1e308, -1e308, float("nan"), float("inf"), "text", "9", True, [], {}, [1.0, "x"],
    10**12, 0.5, 2.5, 1000, {"dist": "normal", "mean": 1.0, "sd": 10.0},
    {"dist": "bogus"}, {"dist": "empirical", "values": []},
])


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"


def to_toml(data: dict) -> str:
    lines = []
    for section, body in data.items():
        if isinstance(body, list) and body and all(isinstance(b, dict) for b in body):
            for item in body:
                lines.append(f"[[{section}]]")
                lines += [f"{k} = {toml_value(v)}" for k, v in item.items()]
        elif isinstance(body, dict):
            lines.append(f"[{section}]")
            lines += [f"{k} = {toml_value(v)}" for k, v in body.items()]
        else:
            lines.insert(0, f"{section} = {toml_value(body)}")
    return "\n".join(lines) + "\n"


def _leaves(data, path=()):
    """Every (container, key) a mutation can touch."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield data, k
            yield from _leaves(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            if isinstance(v, dict):
                yield from _leaves(v, (*path, i))


@st.composite
def mutated(draw):
    data = copy.deepcopy(BASE)
    table = [row[:] for row in TABLE]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["drop", "rename", "duplicate", "value", "table"]))
        if kind == "table":
            row = draw(st.integers(0, len(table) - 1))
            op = draw(st.sampled_from(["ragged+", "ragged-", "nan", "text", "dup-id", "huge"]))
            if op == "ragged+":
                table[row].append("0.9")
            elif op == "ragged-" and len(table[row]) > 1:
                table[row].pop()
            elif op == "dup-id" and len(table) > 2:
                table[2][0] = table[1][0]
            elif op in ("nan", "text", "huge") and row > 0:
                col = draw(st.integers(0, len(table[row]) - 1))
                table[row][col] = {"nan": "", "text": "abc", "huge": "1e308"}[op]
            continue
        spots = list(_leaves(data))
        container, key = draw(st.sampled_from(spots))
        if kind == "drop":
            container.pop(key)
        elif kind == "rename":
            container[key + draw(st.sampled_from(["_", "x", "s"]))] = container.pop(key)
        elif kind == "duplicate" and isinstance(data.get("groups"), list) and data["groups"]:
            data["groups"].append(copy.deepcopy(data["groups"][0]))
        else:
            # A copy: a later mutation of this case must not change the shared pool (Hypothesis
            # then sees its strategy draw differently for the same choices).
            container[key] = copy.deepcopy(draw(ODD_VALUES))
    return data, table


@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=mutated())
def test_any_mutation_runs_or_fails_with_one_keyed_line(case, tmp_path_factory, capsys):
    data, table = case
    folder = tmp_path_factory.mktemp("mut")
    (folder / "v.csv").write_text("\n".join(",".join(r) for r in table) + "\n")
    text = to_toml(data)
    (folder / "s.toml").write_text(text)
    out = folder / "out"
    capsys.readouterr()
    code = main(["run", str(folder / "s.toml"), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err
    if code == 0:
        assert (out / "manifest.json").is_file()
    else:
        assert code == 2, err
        lines = [ln for ln in err.strip().splitlines() if not ln.startswith("fleetsim: warning")]
        assert len(lines) == 1, err
        assert re.match(r"^fleetsim: error: [A-Za-z_\-\[\]0-9.]+[:]", lines[0]), lines[0]
        assert not out.exists()
    assert not [p for p in folder.iterdir() if ".partial-" in p.name]
