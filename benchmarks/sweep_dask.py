"""Issue 35's goal, side by side: a sweep's points as Dask tasks against the same sweep locally.

    python benchmarks/sweep_dask.py [SWEEP] [--workers 1,2] [--repeat 1] [--vehicles N]
                                    [--scheduler tcp://host:8786]

Alternates, in fresh folders, ``fleetsim sweep SWEEP --no-figures`` locally and with
``--engine dask --workers W`` for each W (a local cluster of W single-threaded worker processes,
each point a task; or ``--scheduler`` an existing cluster), and prints each wall time, the
ratio to the local sweep's (the goal on a 2-core machine: at most 1.15 for two workers) and
whether every table of the two sweep folders (every point's run included) holds the same
rows (the goal: identical). SWEEP defaults to scenarios/sweeps/every-state-july.toml;
``--vehicles`` overrides its ``groups[0].vehicles``.

On a real cluster nothing changes but the address: start a scheduler and workers where the
sweep's folder is on a file system they share (dask-jobqueue's ``SLURMCluster`` or
``PBSCluster``, the Dask Kubernetes operator's ``KubeCluster``, or ``dask scheduler`` and
``dask worker`` by hand), then ``fleetsim sweep SWEEP --engine dask --scheduler ADDRESS``.
Each point runs where a worker has room, so the time falls with the workers until the points
run out.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def tables(folder: Path) -> dict[str, str]:
    """Every Parquet table under the folder by path: a digest of its rows."""
    return {str(p.relative_to(folder)): hashlib.md5(pd.util.hash_pandas_object(
        pd.read_parquet(p), index=False).values.tobytes()).hexdigest()
        for p in sorted(folder.rglob("*.parquet")) if "daily" not in p.parts}


def sweep_file(sweep: Path, vehicles: int | None, where: Path) -> Path:
    if vehicles is None:
        return sweep
    text = sweep.read_text()
    text = re.sub(r'"groups\[0\]\.vehicles" = \d+', f'"groups[0].vehicles" = {vehicles}', text)
    text = re.sub(r'base = "\.\./', f'base = "{sweep.parent.parent}/', text)
    out = where / sweep.name
    out.write_text(text)
    return out


def timed(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fleetsim.cli", "sweep", *args, "--no-figures"],
                   check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("sweep", nargs="?", type=Path,
                        default=ROOT / "scenarios" / "sweeps" / "every-state-july.toml")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--vehicles", type=int)
    parser.add_argument("--scheduler")
    a = parser.parse_args()
    counts = [int(w) for w in a.workers.split(",")]
    times: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(tmp)
        sweep = sweep_file(a.sweep.resolve(), a.vehicles, where)
        for r in range(a.repeat):
            runs = {"local": []}
            runs.update({f"dask {w}": ["--engine", "dask", "--workers", str(w)] for w in counts}
                        if not a.scheduler else
                        {"dask (scheduler)": ["--engine", "dask", "--scheduler", a.scheduler]})
            for name, extra in runs.items():
                out = where / f"{name.replace(' ', '-')}-{r}"
                seconds = timed([str(sweep), "--out", str(out), *extra])
                times.setdefault(name, []).append(seconds)
                print(f"{name}: {seconds:.1f} s", flush=True)
        local = tables(where / "local-0")
        for name in times:
            if name != "local":
                same = tables(where / f"{name.replace(' ', '-')}-0") == local
                ratio = statistics.median(times[name]) / statistics.median(times["local"])
                print(f"{name}: median {statistics.median(times[name]):.1f} s, "
                      f"{ratio:.2f}x local, tables {'identical' if same else 'DIFFER'}")


if __name__ == "__main__":
    main()
