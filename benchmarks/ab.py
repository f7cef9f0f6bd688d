"""Two fleetsim trees side by side: ``fleetsim run`` of one scenario from each, alternated.

    python benchmarks/ab.py OLD_TREE NEW_TREE [--repeat 12] [--vehicles 1000000]
                            [--scenario benchmarks/fleet.toml] [-- RUN ARGS]

Each tree is a folder holding a ``fleetsim/`` package (a ``git worktree``, or
``git archive HEAD fleetsim | tar -x -C DIR``). Every run is the command line as a user runs it
(``console()``, so the command's own settings apply) on ``benchmarks/fleet.toml`` (or
``--scenario``, every group's ``vehicles =`` line set) with the given number of vehicles, into a
fresh folder, and prints the medians of wall time and of user + system
CPU-seconds of each tree.

Why a script: the runs start in an empty temporary folder with the tree first on ``PYTHONPATH``.
``python -c`` puts the *current directory* first on ``sys.path``, so a comparison started from
the project's root imports the root's ``fleetsim`` for both trees and compares a tree with itself
(this happened: benchmarks/README.md, 2026-12-15, second session).
"""

from __future__ import annotations

import argparse
import compileall
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUN = ("import sys; from fleetsim.cli import console; "
       "sys.argv = ['fleetsim', 'run'] + sys.argv[1:]; console()")


def one_run(tree: Path, scenario: Path, out: Path, extra: list[str]) -> tuple[float, float]:
    """Wall seconds and CPU-seconds (user + system, children included) of one run."""
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", RUN, str(scenario), "--out", str(out), *extra],
                   cwd=out.parent, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def imported_from(tree: Path, cwd: Path) -> str:
    env = dict(os.environ, PYTHONPATH=str(tree))
    return subprocess.run([sys.executable, "-c", "import fleetsim; print(fleetsim.__file__)"],
                          cwd=cwd, env=env, capture_output=True, text=True, check=True).stdout


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    p.add_argument("--repeat", type=int, default=12, help="alternated pairs")
    p.add_argument("--vehicles", type=int, default=1_000_000)
    p.add_argument("--scenario", type=Path, default=HERE / "fleet.toml",
                   help="a scenario without files of its own (its groups' vehicles are set)")
    p.add_argument("extra", nargs="*", help="arguments for fleetsim run, after --")
    args = p.parse_args()
    trees = {"old": args.old.resolve(), "new": args.new.resolve()}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, tree in trees.items():  # each tree must be the one imported
            # The bytecode an install has (this sandbox sets PYTHONDONTWRITEBYTECODE).
            compileall.compile_dir(str(tree / "fleetsim"), quiet=1)
            where = imported_from(tree, tmp)
            if not where.startswith(str(tree)):
                sys.exit(f"{name}: fleetsim imports from {where.strip()}, not from {tree}")
        scenario = tmp / "fleet.toml"
        scenario.write_text(re.sub(r"(?m)^vehicles = \d+$", f"vehicles = {args.vehicles}",
                                   args.scenario.read_text()))
        runs: dict[str, list[tuple[float, float]]] = {"old": [], "new": []}
        for i in range(args.repeat + 1):  # the first pair warms the caches and is dropped
            for name, tree in trees.items():
                out = tmp / f"{name}-{i}"
                result = one_run(tree, scenario, out, args.extra)
                shutil.rmtree(out)
                if i:
                    runs[name].append(result)
    for name, rs in runs.items():
        print(f"{name}: wall median {statistics.median(r[0] for r in rs):.3f} s, CPU median "
              f"{statistics.median(r[1] for r in rs):.2f} s;  "
              + " ".join(f"{r[0]:.2f}" for r in rs))


if __name__ == "__main__":
    main()
