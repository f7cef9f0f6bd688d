"""Throughput and memory of fleetsim, every figure measured side by side in one invocation.

    python benchmarks/throughput.py                 # the full table (about 3 minutes)
    python benchmarks/throughput.py --quick         # 10^4..10^6 and agents 10^3 only

Rows:
* ``run vectorized N``: end to end through ``fleetsim.run`` with the default outputs (Parquet,
  curves, fits, aggregate, comparison; figures off), a 120-hour park, each in its own child
  process so that its peak resident memory is its own (``resource.getrusage``).
* ``run agents N``: the same run with one SimPy process per vehicle, the obvious SimPy model.
* ``run activity N``: the vectorized run with ``[activity] source = "moves-sample"``: every
  vehicle drives its own MOVES sample days after the default 7 spin-up days (goal: at most
  3x the parked run's wall time and 1.5 GB).
* ``stepper`` and ``probe``: the vectorized stepper alone on 10^6 vehicles, and the
  memory-bandwidth probe on the same arrays: the fewest NumPy passes any stepper needs per hour
  (warming: S·g, +load, min(load, f·K); cooling: load·retained), with no outputs at all.

Every run also checks the fleet's totals, so a speed-up cannot hide a behaviour change: the mean
TVG per vehicle must equal S̄ · TVG(72→96 °F) · 5 days (Wade–Reddy, telescoped), and the mean TVV
must equal the value pinned in ``expected_totals.json`` (same seed, same vehicles) to 1e-9.
"""

from __future__ import annotations

import argparse
import compileall
import dataclasses
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

HERE = Path(__file__).resolve().parent
HOURS = 120
EXPECTED = HERE / "expected_totals.json"


def scenario(n: int, activity: bool = False):
    import fleetsim
    from fleetsim.config import Activity
    from fleetsim.scenario import DEFAULT_SPIN_UP_DAYS

    s = fleetsim.load_scenario(HERE / "fleet.toml")
    s = dataclasses.replace(s, groups=(dataclasses.replace(s.groups[0], vehicles=n),))
    # What a scenario with source = "moves-sample" gets: its default spin-up days included.
    sample = Activity(source="moves-sample", spin_up_days=DEFAULT_SPIN_UP_DAYS)
    return dataclasses.replace(s, activity=sample) if activity else s


def child(n: int, engine: str) -> dict:
    """One end-to-end run in this process; prints its figures as JSON."""
    import fleetsim
    from fleetsim.physics.vapor import tank_vapor_generated

    activity = engine == "activity"
    s = scenario(n, activity)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = fleetsim.run(s, Path(tmp) / "run", engine="vectorized" if activity else engine,
                              figures=False)
        seconds = time.perf_counter() - t0
        max_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        summary = result.summary.iloc[0]
        sum_ws = sum_w = 0.0  # read back in batches: the check must not cost the memory it measures
        for batch in pq.ParquetFile(result.path / "vehicles.parquet").iter_batches(
                columns=["headspace_gal", "weight"]):
            w = batch.column("weight").to_numpy()
            sum_ws += float(w @ batch.column("headspace_gal").to_numpy())
            sum_w += float(w.sum())
        mean_headspace = sum_ws / sum_w
    expected_tvg = mean_headspace * 5 * tank_vapor_generated(9.0, 72.0, 96.0, ethanol_pct=10.0)
    return {"n": n, "engine": engine, "seconds": seconds, "tvg_g": float(summary.tvg_g),
            "tvv_g": float(summary.tvv_g), "expected_tvg_g": expected_tvg,
            "max_rss_mb": max_rss_mb}


def cli_child(n: int) -> dict:
    """``fleetsim run`` on the command line, default outputs and figures, imports included."""
    import fleetsim

    with tempfile.TemporaryDirectory() as tmp:
        s = scenario(n)
        path = Path(tmp) / "s.toml"
        path.write_text(s.source_text.replace("vehicles = 1000", f"vehicles = {n}"))
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "fleetsim.cli", "run", str(path), "--out",
                               str(Path(tmp) / "run")], capture_output=True, text=True,
                              env={**__import__("os").environ, "MPLBACKEND": "Agg"})
        seconds = time.perf_counter() - t0
        if proc.returncode:
            sys.exit(f"cli run failed:\n{proc.stderr}")
        summary = __import__("pandas").read_parquet(Path(tmp) / "run" / "comparison.parquet")
        figures = sorted(p.name for p in (Path(tmp) / "run" / "figures").iterdir())
    del fleetsim
    assert len(figures) == 4, figures  # the default outputs, figures included
    tvv = float(summary.per_vehicle_tvv_g.sum())
    pinned = json.loads(EXPECTED.read_text()).get(str(n))
    assert pinned is None or abs(tvv - pinned) <= 1e-9 * pinned, (tvv, pinned)
    return {"n": n, "engine": "cli+figures", "seconds": seconds, "tvv_g": tvv,
            "max_rss_mb": float("nan")}


def obvious_child(n: int) -> dict:
    sys.path.insert(0, str(HERE))
    from obvious_simpy import run

    seconds, tvg, tvv = run(n, HOURS)
    return {"n": n, "engine": "obvious SimPy", "seconds": seconds, "tvg_g": tvg, "tvv_g": tvv,
            "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def run_child(n: int, engine: str) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", str(n), engine],
                          capture_output=True, text=True, check=False)
    if proc.returncode:
        sys.exit(f"child run {engine} {n} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def stepper_and_probe(n: int, repeats: int = 3) -> tuple[float, float]:
    """Best-of-``repeats`` seconds of the vectorized stepper and of the bandwidth probe."""
    from fleetsim.engine import vectorized
    from fleetsim.engine.timeline import build_timeline
    from fleetsim.fleet import plan_fleet

    s = scenario(n)
    tl = build_timeline(s)
    chunk = plan_fleet(s).build(0, 0, n)
    per_gal, _ = vectorized.unit_tvg_by_fuel(chunk, tl, s.environment.pressure_inhg)
    warming = tl.t_now_f > tl.t_prev_f
    retained = (1 - 0.238) ** ((tl.t_prev_f - tl.t_now_f) / tl.reference_drop_f)
    headspace, capacity = chunk.headspace_gal, chunk.effective_capacity_g
    best_step = best_probe = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        vectorized.run_chunk(chunk, tl, pressure_inhg=s.environment.pressure_inhg,
                             initial_load_g=0.0, trace_vehicles=0)
        best_step = min(best_step, time.perf_counter() - t0)
        load, tmp = np.zeros(n), np.empty(n)
        t0 = time.perf_counter()
        for k in range(tl.n_steps):
            if warming[k]:
                np.multiply(headspace, per_gal[0, k], out=tmp)
                np.add(load, tmp, out=load)
                np.minimum(load, capacity, out=load)
            else:
                np.multiply(load, retained[k], out=load)
        best_probe = min(best_probe, time.perf_counter() - t0)
    return best_step, best_probe


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--child", nargs=2, metavar=("N", "ENGINE"), help=argparse.SUPPRESS)
    p.add_argument("--pin", action="store_true", help="rewrite expected_totals.json")
    p.add_argument("--peer", action="store_true",
                   help="fleetsim run on the command line (10^6, figures) beside the obvious "
                        "SimPy model and the agents stepper (10^4)")
    p.add_argument("--repeat", type=int, default=3,
                   help="--peer, --activity: interleaved runs of each")
    p.add_argument("--activity", action="store_true",
                   help="only 10^6 parked and 10^6 with moves-sample activity, side by side")
    args = p.parse_args()
    if args.child:
        n, engine = int(args.child[0]), args.child[1]
        rows = {"cli": cli_child, "obvious": obvious_child}
        print(json.dumps(rows[engine](n) if engine in rows else child(n, engine)))
        return
    if args.peer:
        # The bytecode a user's install has (this sandbox sets PYTHONDONTWRITEBYTECODE, so
        # without this every run would compile fleetsim's modules again: ~0.25 s).
        compileall.compile_dir(str(HERE.parent / "fleetsim"), quiet=1)
        # Interleaved repeats, the median of each: the machine is shared and noisy.
        runs = {"cli+figures": [], "obvious SimPy": [], "agents": []}
        for _ in range(args.repeat):
            for r in (run_child(10**6, "cli"), run_child(10**4, "obvious"),
                      run_child(10**4, "agents")):
                runs[r["engine"]].append(r)
        print(f"fleetsim vs the obvious SimPy model, {HOURS}-hour park, one invocation, "
              f"median of {args.repeat} interleaved runs\n")
        print(f"{'run':<24}{'vehicles':>12}{'seconds':>10}{'veh-h/s':>14}  all runs [s]")
        rate = {}
        for engine, rs in runs.items():
            seconds = statistics.median(r["seconds"] for r in rs)
            rate[engine] = rs[0]["n"] * HOURS / seconds
            print(f"{engine:<24}{rs[0]['n']:>12,}{seconds:>10.2f}{rate[engine]:>14,.0f}  "
                  + " ".join(f"{r['seconds']:.2f}" for r in rs))
        print(f"\nfleetsim run (CLI, figures) vs the obvious model: "
              f"{rate['cli+figures'] / rate['obvious SimPy']:,.1f}x per vehicle-hour "
              f"(goal >= 100x)")
        print(f"agents stepper vs the obvious model: "
              f"{rate['obvious SimPy'] / rate['agents']:,.2f}x slower end to end (goal <= 2x)")
        return

    if args.activity:
        # Interleaved pairs, the median of each (``--repeat``): the machine is shared and noisy.
        pairs = [(run_child(10**6, "vectorized"), run_child(10**6, "activity"))
                 for _ in range(args.repeat)]
        medians = [statistics.median(p[i]["seconds"] for p in pairs) for i in (0, 1)]
        assert all(p[i]["tvv_g"] == pairs[0][i]["tvv_g"] for p in pairs for i in (0, 1))
        print_rows([{**pairs[0][i], "seconds": medians[i]} for i in (0, 1)], {}, args.pin)
        for i, name in enumerate(("parked", "activity")):
            print(f"{name} runs [s]: " + " ".join(f"{p[i]['seconds']:.2f}" for p in pairs)
                  + "; peak [MB]: " + " ".join(f"{p[i]['max_rss_mb']:.0f}" for p in pairs))
        ratios = sorted(p[1]["seconds"] / p[0]["seconds"] for p in pairs)
        print(f"\nactivity (7 spin-up days) vs parked at 10^6: {medians[1] / medians[0]:.2f}x "
              f"the wall time, median of {args.repeat} interleaved pairs (pairs "
              f"{ratios[0]:.2f}-{ratios[-1]:.2f}x; goal <= 3x), peak "
              f"{max(p[1]['max_rss_mb'] for p in pairs):.0f} MB (goal <= 1500 MB)")
        return
    sizes = [10**4, 10**5, 10**6] if args.quick else [10**4, 10**5, 10**6, 10**7]
    agent_sizes = [10**3] if args.quick else [10**3, 10**4]
    rows = [run_child(n, "vectorized") for n in sizes]
    rows += [run_child(n, "agents") for n in agent_sizes]
    rows += [run_child(10**6, "activity")]
    step_s, probe_s = stepper_and_probe(10**6)

    expected = print_rows(rows, {}, args.pin)
    print(f"{'stepper vectorized':<24}{10**6:>12,}{step_s:>10.3f}{10**6 * HOURS / step_s:>14,.0f}")
    print(f"{'probe (bandwidth)':<24}{10**6:>12,}{probe_s:>10.3f}{10**6 * HOURS / probe_s:>14,.0f}")
    e2e = {r["n"]: r["n"] * HOURS / r["seconds"] for r in rows if r["engine"] == "vectorized"}
    agents = max(r["n"] * HOURS / r["seconds"] for r in rows if r["engine"] == "agents")
    print(f"\nend to end at 10^6 vs the agents stepper's best: {e2e[10**6] / agents:,.0f}x "
          f"(goal >= 100x)")
    print(f"vectorized stepper vs bandwidth probe: {step_s / probe_s:.2f}x slower (goal <= 3x)")
    if args.pin or not EXPECTED.exists():
        EXPECTED.write_text(json.dumps(expected, indent=2) + "\n")


def print_rows(rows: list[dict], _unused: dict, pin: bool) -> dict:
    """The table, with the totals checks that stop a speed-up from hiding a change."""
    expected = json.loads(EXPECTED.read_text()) if EXPECTED.exists() else {}
    print(f"fleetsim throughput, {HOURS}-hour park, this machine, one invocation\n")
    print(f"{'run':<24}{'vehicles':>12}{'seconds':>10}{'veh-h/s':>14}{'peak RSS MB':>13}"
          f"{'TVG g/veh':>11}{'TVV g/veh':>11}")
    for r in rows:
        rate = r["n"] * HOURS / r["seconds"]
        print(f"{'run ' + r['engine']:<24}{r['n']:>12,}{r['seconds']:>10.2f}{rate:>14,.0f}"
              f"{r['max_rss_mb']:>13,.0f}{r['tvg_g']:>11.4f}{r['tvv_g']:>11.4f}")
        activity = r["engine"] == "activity"
        if not activity:  # driving hours generate no vapor: the telescoped total is for parks
            assert abs(r["tvg_g"] - r["expected_tvg_g"]) <= 1e-9 * r["expected_tvg_g"], r
        key = f"{r['n']}" + ("-activity-7-spin-up" if activity else "")
        if key in expected and not pin:
            assert abs(r["tvv_g"] - expected[key]) <= 1e-9 * max(expected[key], 1e-9), (
                f"TVV changed for {key} vehicles: {r['tvv_g']!r} vs pinned {expected[key]!r}")
        expected.setdefault(key, r["tvv_g"])
    if pin or any(k not in json.loads(EXPECTED.read_text() if EXPECTED.exists() else "{}")
                  for k in expected):
        EXPECTED.write_text(json.dumps(expected, indent=2) + "\n")
    return expected


if __name__ == "__main__":
    main()
