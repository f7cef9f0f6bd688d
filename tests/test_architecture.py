"""The layering of docs/architecture.md: every import points down, none in a cycle, imports
inside functions included (they hide circles; they do not remove them)."""

from __future__ import annotations

import ast

from .conftest import ROOT

PACKAGE = ROOT / "fleetsim"

#: docs/architecture.md's layers, top (0) first; a module may import its own layer or above.
#: The parameter sets are data: physics reads them, they import no physics.
LAYERS = [
    ["fleetsim.version", "fleetsim.errors", "fleetsim.threads", "fleetsim.process",
     "fleetsim.interrupts", "fleetsim.concurrency",
     "fleetsim.progress"],
    ["fleetsim.params"],
    ["fleetsim.physics"],
    ["fleetsim.config", "fleetsim.draws", "fleetsim.tables"],
    ["fleetsim.moves"],
    ["fleetsim.scenario"],
    ["fleetsim.fleet", "fleetsim.activity"],
    ["fleetsim.engine"],
    ["fleetsim.aggregate", "fleetsim.analysis"],
    ["fleetsim.io"],
    ["fleetsim.runner", "fleetsim.sweep", "fleetsim.reconstruct", "fleetsim.plot",
     "fleetsim.sweep_plot",
     "fleetsim.figures", "fleetsim.cli", "fleetsim"],
]


def modules() -> dict[str, set[str]]:
    """Every fleetsim module and the fleetsim modules it imports, anywhere in its code."""
    paths = {}
    for p in PACKAGE.rglob("*.py"):
        parts = p.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        paths[name] = p

    def resolve(name: str) -> str:
        while name not in paths:
            name = name.rpartition(".")[0]
        return name

    graph = {}
    for name, p in paths.items():
        deps = set()
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                deps |= {resolve(a.name) for a in node.names if a.name.startswith("fleetsim")}
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("fleetsim"):
                for a in node.names:
                    full = f"{node.module}.{a.name}"
                    deps.add(resolve(full) if full in paths else resolve(node.module))
        graph[name] = deps - {name}
    return graph


def layer_of(module: str) -> int:
    best = None
    for i, layer in enumerate(LAYERS):
        for prefix in layer:
            if module == prefix or module.startswith(prefix + "."):
                if best is None or len(prefix) > best[1]:
                    best = (i, len(prefix))
    assert best is not None, f"{module} is in no layer of docs/architecture.md"
    return best[0]


def test_every_import_points_down_or_within_its_layer():
    graph = modules()
    upward = [(m, d) for m, deps in graph.items() for d in deps
              if layer_of(d) > layer_of(m) and m != "fleetsim"]
    assert upward == []


def test_no_import_cycles():
    graph = modules()
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(m, stack):
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycle.extend(stack[stack.index(d):] + [d])
                return True
            if d not in state and visit(d, stack + [d]):
                return True
        state[m] = 2
        return False

    for m in sorted(graph):
        if m not in state and visit(m, [m]):
            break
    assert cycle == []


def test_the_documented_layers_name_every_module():
    for m in modules():
        layer_of(m)


#: issue 31's sizes: a function longer than this, or taking more parameters, is split or
#: given an options object (FitOptions, RunArguments, BootstrapGroup show how).
MAX_LINES, MAX_PARAMETERS = 80, 8


def _functions(root=PACKAGE):
    for p in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
                n_params = len([x for x in names if x not in ("self", "cls")])
                yield (f"{p.relative_to(root.parent)}:{node.lineno} {node.name}",
                       node.end_lineno - node.lineno + 1, n_params)


def test_no_function_is_longer_than_80_lines_or_takes_more_than_8_parameters():
    big = [f"{where}: {lines} lines, {n} parameters" for where, lines, n in _functions()
           if lines > MAX_LINES or n > MAX_PARAMETERS]
    assert not big, "\n".join(big)


def test_the_size_rule_sees_a_long_function_and_a_long_signature(tmp_path):
    # The rule itself, on a package written out to break it (it must be able to fail).
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text(
        "class C:\n    def f(self, a, b, c, d, e, f, g, h, *, i=1):\n" + "        x = 1\n" * 79)
    [(where, lines, n)] = _functions(tmp_path / "pkg")
    assert (where, lines, n) == ("pkg/m.py:2 f", 80, 9)
