"""Issue 22's goal, side by side: a MOVES default fleet with activity against a plain park.

    python benchmarks/moves_fleet.py [--vehicles 1000000] [--repeat 1] [--fits | --no-fits]

Alternates, in fresh folders, ``fleetsim run`` (figures on, as a user runs it) of

* ``plain``: benchmarks/fleet.toml, one 120-hour park of N vehicles;
* ``moves``: scenarios/az-july-2020-cars.toml with N vehicles (MOVES' 2020 cars, 41 model
  years, MOVES sample days with their spin-up week, MOVES' convention), bootstrap off;

and prints each run's wall seconds, the manifest's simulation seconds and the run's own
(``seconds.total``: from the run's start to its folder in place, without the interpreter's start
and exit), the median ratio moves / plain (the goal: at most 3) and the share of the MOVES run
after its simulation, of its wall time and of the run's own, and that share split into the
analysis (the manifest's ``seconds.analysis``: the goal, under a third) and the figures' wait
(``seconds.figures``). Each group's analysis starts as soon as it is stepped, so most of it falls
inside the simulation's seconds; what follows is the last groups' analysis, the fleet's tables
and the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RUN = ("import sys; from fleetsim.cli import console; "
       "sys.argv = ['fleetsim', 'run'] + sys.argv[1:]; console()")


def scenario_text(kind: str, vehicles: int, fits: bool) -> tuple[str, Path]:
    if kind == "plain":
        text = (HERE / "fleet.toml").read_text().replace("vehicles = 1000",
                                                          f"vehicles = {vehicles}")
        return text, HERE
    text = (ROOT / "scenarios" / "az-july-2020-cars.toml").read_text()
    text = text.replace("vehicles = 100000", f"vehicles = {vehicles}")
    if not fits:
        text += "\n[analysis]\nfits = false\n"
    return text, ROOT / "scenarios"


def one_run(kind: str, vehicles: int, fits: bool, work: Path, i: int) -> tuple:
    text, _ = scenario_text(kind, vehicles, fits)
    path = work / f"{kind}-{i}.toml"
    path.write_text(text)
    out = work / f"out-{kind}-{i}"
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", RUN, str(path), "--out", str(out)],
                   check=True, env=env, cwd=work, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    seconds = json.loads((out / "manifest.json").read_text())["seconds"]
    return (wall, float(seconds["simulation"]), float(seconds["total"]),
            float(seconds["analysis"]), float(seconds["figures"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--fits", action=argparse.BooleanOptionalAction, default=True)
    args = ap.parse_args()
    runs: dict[str, list] = {"plain": [], "moves": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for kind in runs:
                run = one_run(kind, args.vehicles, args.fits, Path(tmp), i)
                runs[kind].append(run)
                wall, sim, total, analysis, figures = run
                print(f"{kind:5s} run {i + 1}: {wall:7.2f} s wall, simulation {sim:6.2f} s, "
                      f"then the analysis {analysis:5.2f} s and the figures {figures:5.2f} s; "
                      f"the run's own {total:6.2f} s", flush=True)
    plain = statistics.median(r[0] for r in runs["plain"])
    moves = statistics.median(r[0] for r in runs["moves"])
    sim = statistics.median(r[1] for r in runs["moves"])
    after = statistics.median((r[2] - r[1]) / r[2] for r in runs["moves"])
    analysis = statistics.median(r[3] / r[2] for r in runs["moves"])
    figures = statistics.median(r[4] / r[2] for r in runs["moves"])
    print(f"median: plain {plain:.2f} s, moves {moves:.2f} s: ratio {moves / plain:.2f} "
          f"(goal <= 3); the MOVES run after its simulation: {moves - sim:.2f} s = "
          f"{(moves - sim) / moves:.0%} of its wall time (interpreter start and exit included), "
          f"{after:.0%} of the run's own time (the manifest's): the analysis {analysis:.0%} "
          f"(goal < 33 %), the figures {figures:.0%}; fits {'on' if args.fits else 'off'}")


if __name__ == "__main__":
    main()
