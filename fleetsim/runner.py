"""One scenario, one run: build the fleet chunk by chunk, step it, analyse, write the folder.

The run streams vehicle rows to Parquet as chunks finish (memory is bounded by the chunk size),
keeps per-group weighted hourly sums, a trace sample and (for fleets up to
``analysis.curves.KEEP_VEHICLES``) the curve columns, then computes the curves, fits, the
aggregate method and the comparison from those, and renames the finished folder into place.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from fleetsim import __version__, activity
from fleetsim.activity import StepEvents
from fleetsim.analysis.curves import CurveColumns
from fleetsim.engine import agents, vectorized
from fleetsim.engine.results import DAILY_FIELDS, ChunkResult, snap_chunk_size
from fleetsim.engine.summary import GroupTotals, summarize
from fleetsim.engine.timeline import Timeline, build_timeline
from fleetsim.errors import FleetsimInputError, warn
from fleetsim.fleet import FleetChunk, FleetPlan, plan_fleet
from fleetsim.io.folders import hold_signals, note_left
from fleetsim.io.schema import constant_text
from fleetsim.io.writer import RunWriter, check_target
from fleetsim.plot_process import EARLY_FIGURES, FIGURE_NAMES, PlotProcess
from fleetsim.progress import Progress
from fleetsim.scenario import Scenario

STEPPERS = {"vectorized": vectorized.run_chunk, "agents": agents.run_chunk}
_VEHICLE_COLUMNS = ("weight", "tank_gal", "fill_fraction", "headspace_gal", "canister_g",
                    "capacity_fraction", "rvp_psi", "ethanol_pct", "backpurge_fraction")
HOURLY_ROWS_PER_GROUP = 1_000_000
BUILD_AHEAD = 1
SAMPLING_CHECK_CHUNK = 1 << 20


class HourlyVehicleSink:
    """Streams opt-in per-vehicle hourly rows as row groups of about a million rows."""

    def __init__(self, writer: RunWriter, chunk: FleetChunk, timeline: Timeline):
        self.writer, self.chunk, self.timeline = writer, chunk, timeline
        self.buffer: list[tuple[int, list[np.ndarray]]] = []
        self.rows = 0

    def __call__(self, k, tvg, tvv, backpurge, load) -> None:
        self.buffer.append((k, [tvg.copy(), tvv.copy(), backpurge.copy(), load.copy()]))
        self.rows += len(load)
        if self.rows >= HOURLY_ROWS_PER_GROUP:
            self.flush()

    def flush(self) -> None:
        if not self.buffer:
            return
        n = len(self.chunk)
        ks = np.array([k for k, _ in self.buffer])
        cols = [np.concatenate([v[i] for _, v in self.buffer]) for i in range(4)]
        self.writer.append("vehicle_hourly", {
            "vehicle_id": np.tile(self.chunk.vehicle_id, len(ks)),
            "group": constant_text(self.chunk.group, n * len(ks)),
            "hour": np.repeat(self.timeline.step_hour[ks], n).astype(np.int32),
            "day": np.repeat(self.timeline.step_day[ks] + 1, n).astype(np.int32),
            "tvg_g": cols[0], "tvv_g": cols[1], "backpurge_g": cols[2], "load_g": cols[3],
        })
        self.buffer, self.rows = [], 0


@dataclass
class RunResult:
    """A finished run: its folder and its tables (read from the Parquet files when asked)."""

    path: Path
    scenario: Scenario
    summary: pd.DataFrame
    _tmp: tempfile.TemporaryDirectory | None = None

    def table(self, name: str) -> pd.DataFrame:
        """A result table; the dask engine writes the vehicle tables as folders of parts."""
        path = self.path / f"{name}.parquet"
        return pd.read_parquet(path if path.exists() else self.path / name)

    vehicles = property(lambda self: self.table("vehicles"))
    vehicle_daily = property(lambda self: self.table("vehicle_daily"))
    fleet_hourly = property(lambda self: self.table("fleet_hourly"))
    curves = property(lambda self: self.table("curves"))
    fits = property(lambda self: self.table("fits"))
    comparison = property(lambda self: self.table("comparison"))
    traces = property(lambda self: self.table("traces"))

    @property
    def manifest(self) -> dict:
        return json.loads((self.path / "manifest.json").read_text())

    def __repr__(self) -> str:
        return (f"RunResult(path={str(self.path)!r}, scenario={self.scenario.name!r}, "
                f"groups={len(self.summary)}, vehicles={int(self.summary['vehicles'].sum()):,})")


def prepared_chunks(scenario: Scenario, plan: FleetPlan, timeline: Timeline, chunk_size: int):
    """(group index, chunk, its activity) for every chunk in order, the next one built on a
    thread while the caller steps this one.

    Sampling the fleet and laying the trips on the steps (compiled, GIL released) cost as much
    as stepping with per-vehicle activity; on a second core they no longer add to it. One chunk
    ahead at most, so memory stays bounded. The values do not depend on where they are built.
    """
    def prepare(gi, start, stop):
        chunk = plan.build(gi, start, stop)
        return gi, chunk, activity.chunk_events(scenario, plan.trip_table, chunk, timeline)

    pool = ThreadPoolExecutor(BUILD_AHEAD, thread_name_prefix="fleetsim-build")
    try:
        ahead: list = []
        for spec in plan.chunks(chunk_size):
            ahead.append(pool.submit(prepare, *spec))
            if len(ahead) > BUILD_AHEAD:
                yield ahead.pop(0).result()
        for future in ahead:
            yield future.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def step_chunk(scenario: Scenario, chunk: FleetChunk, timeline: Timeline, engine: str,
               on_hour=None, events: StepEvents | None = None) -> ChunkResult:
    """Run one chunk of vehicles through the chosen stepper."""
    # A chunk whose vehicles all stay parked runs the parked path: the same numbers, exactly.
    return STEPPERS[engine](chunk, timeline, pressure_inhg=scenario.environment.pressure_inhg,
                            initial_load_g=scenario.canister.initial_load_g,
                            trace_vehicles=scenario.output.trace_vehicles, on_hour=on_hour,
                            events=None if events is None or events.trivial else events)


def moves_columns(chunk: FleetChunk, moves) -> dict:
    """model_year, age, leaking and tvv_equation of a MOVES fleet's vehicles (else empty)."""
    n = len(chunk)
    return {"model_year": np.full(n, moves.model_year if moves else -1, dtype=np.int32),
            "age": np.full(n, moves.age if moves else -1, dtype=np.int32),
            "leaking": chunk.leaks > 0,
            "tvv_equation": constant_text(moves.tvv_equation if moves else "", n)}


def chunk_tables(chunk: FleetChunk, res: ChunkResult, n_days: int,
                 events: StepEvents | None = None,
                 activity: str = "fleet-events", moves=None) -> tuple[dict, dict]:
    """The rows of vehicles.parquet and vehicle_daily.parquet for one chunk."""
    return vehicle_rows(chunk, activity, moves), daily_rows(chunk, res, n_days, events)


def vehicle_rows(chunk: FleetChunk, activity: str = "fleet-events", moves=None) -> dict:
    """The rows of vehicles.parquet for one chunk."""
    n = len(chunk)
    return {"vehicle_id": chunk.vehicle_id, "group": constant_text(chunk.group, n),
            **{c: getattr(chunk, c) for c in _VEHICLE_COLUMNS},
            "effective_capacity_g": chunk.effective_capacity_g,
            "activity": constant_text(activity, n),
            **moves_columns(chunk, moves)}


def daily_rows(chunk: FleetChunk, res: ChunkResult, n_days: int,
               events: StepEvents | None = None) -> dict:
    """The rows of vehicle_daily.parquet for one chunk: vehicle-major, days within."""
    n = len(chunk)
    daily = {"vehicle_id": np.repeat(chunk.vehicle_id, n_days),
             "group": constant_text(chunk.group, n * n_days),
             "day": np.tile(np.arange(1, n_days + 1, dtype=np.int32), n)}
    for f in DAILY_FIELDS:
        daily[f] = res.daily[f].T.ravel()  # the stepper's (day, vehicle) arrays, transposed
    daily["trips"] = (events.trips_started.T.ravel().astype(np.int32) if events is not None
                      else np.zeros(n * n_days, dtype=np.int32))
    daily["drive_min"] = (events.drive_min.T.ravel() if events is not None
                          else np.zeros(n * n_days))
    return daily


def default_out_dir(scenario: Scenario) -> Path:
    return Path("outputs") / scenario.name


def protected_paths(scenario: Scenario) -> list[Path]:
    """The user's own files a run reads: never inside a folder it may replace."""
    return [p for p in (scenario.path, *(g.table for g in scenario.groups)) if p is not None]


def check_run_options(scenario: Scenario, engine, chunk_size, workers, scheduler):
    """The run's engine and chunk size, after refusing options that would do nothing."""
    engine = engine or scenario.engine
    if engine not in (*STEPPERS, "dask"):
        raise FleetsimInputError(f"engine (--engine): must be one of vectorized, agents, dask, "
                                 f"got {engine!r}")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(
            chunk_size, int | np.integer) or chunk_size < 1):
        raise FleetsimInputError(f"chunk_size (--chunk-size): must be a whole number >= 1, "
                                 f"got {chunk_size!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(
            workers, int | np.integer) or workers < 1):
        raise FleetsimInputError(f"workers (--workers): must be a whole number >= 1, "
                                 f"got {workers!r}")
    for name, value in (("workers", workers), ("scheduler", scheduler)):
        if value is not None and engine != "dask":
            raise FleetsimInputError(f"{name} (--{name}): only used with --engine dask "
                                     f"(this run's engine is {engine!r})")
    if workers is not None and scheduler is not None:
        raise FleetsimInputError("workers (--workers): give --workers (a local cluster) or "
                                 "--scheduler (an existing one), not both")
    return engine, snap_chunk_size(chunk_size or scenario.output.chunk_size)


def preflight(scenario: Scenario, *, sample: bool = False) -> tuple[FleetPlan, Timeline]:
    """What a run checks before it steps: the tables and the timeline. With ``sample``
    (``fleetsim validate``) every vehicle is also built, so a distribution that draws values
    a run would reject is caught without running."""
    plan = plan_fleet(scenario)
    timeline = build_timeline(scenario)
    if sample:
        largest = 0.0
        for gi, start, stop in plan.chunks(SAMPLING_CHECK_CHUNK):
            chunk = plan.build(gi, start, stop)
            largest = max(largest, float(chunk.effective_capacity_g.max()))
        check_initial_load(scenario, largest)
    return plan, timeline


def check_initial_load(scenario: Scenario, largest_capacity_g: float) -> None:
    initial = scenario.canister.initial_load_g
    if initial > largest_capacity_g:
        warn(f"canister.initial_load_g: {initial:g} g is more than any vehicle's effective "
             f"capacity (largest f·K {largest_capacity_g:.4g} g); the excess vents in the "
             "first warming hour")


@contextmanager
def plain_pages():
    """Turn off NumPy's transparent-huge-page advice for the run, then restore it.

    NumPy advises Linux to back every array of 4 MB and more with huge pages (``madvise``;
    ``NUMPY_MADVISE_HUGEPAGE`` is its documented switch, read at import). Where the kernel
    compacts memory to find a huge page on the first touch (``transparent_hugepage/defrag`` =
    ``madvise``, as on the machine of ``benchmarks/``), filling a fresh 10 MB array took 26 ms
    instead of 5 ms, and a run fills a fresh array for every column of every chunk's rows.
    Only where memory comes from changes; no number does. The switch is process-wide: runs in
    two threads of one process may restore it out of order, which affects speed only.
    """
    toggle = getattr(getattr(np, "_core", None), "multiarray", None)
    toggle = getattr(toggle, "_set_madvise_hugepage", None)
    if toggle is None:  # a NumPy without the switch: nothing to do
        yield
        return
    before = toggle(False)
    try:
        yield
    finally:
        toggle(before)


def run(scenario: Scenario, out_dir=None, *, force: bool = False, engine: str | None = None,
        hourly_vehicles: bool | None = None, chunk_size: int | None = None,
        figures: bool = True, progress: bool | None = None, workers: int | None = None,
        scheduler: str | None = None, plotter: PlotProcess | None = None) -> RunResult:
    """Run a scenario and write its folder.

    Parameters
    ----------
    scenario : Scenario
        From :func:`fleetsim.load_scenario`.
    out_dir : path, optional
        The run folder. ``None`` writes into a temporary folder that lives as long as the result.
    force : bool
        Replace an existing folder.
    engine : {"vectorized", "agents", "dask"}, optional
        Overrides the scenario's engine.
    hourly_vehicles : bool, optional
        Also write per-vehicle hourly rows (large).
    chunk_size : int, optional
        Vehicles per chunk (bounded memory); results do not depend on it.
    figures : bool
        Draw the PNG figures.
    progress : bool, optional
        Progress bar on stderr (default: when stderr is a terminal).
    workers, scheduler
        For ``engine="dask"``: local cluster size, or the address of an existing scheduler.
    plotter : PlotProcess, optional
        A figure process already started (the ``fleetsim run`` command starts one before its
        own imports); the run takes it over. Default: one is started here when ``figures``.

    Returns
    -------
    RunResult
    """
    try:
        check_api_arguments(scenario, out_dir, force=force, hourly_vehicles=hourly_vehicles,
                            figures=figures, progress=progress)
        with plain_pages():
            return _run(scenario, out_dir, force, engine, hourly_vehicles, chunk_size, figures,
                        progress, workers, scheduler, plotter)
    except BaseException:
        if plotter is not None:  # taken over: a run that fails, even before it starts, stops it
            plotter.kill()
        raise


def check_api_arguments(scenario, out_dir, **flags) -> None:
    """Refuse, in the one input-error type naming the argument, what a caller from Python could
    pass that the command line cannot: another object for the scenario or the folder, a string
    for a switch (``force="no"`` is not true)."""
    if not isinstance(scenario, Scenario):
        raise FleetsimInputError(f"scenario: must be a Scenario (fleetsim.load_scenario), "
                                 f"got {type(scenario).__name__}")
    if out_dir is not None and not isinstance(out_dir, str | os.PathLike):
        raise FleetsimInputError(f"out_dir: must be a path (str or os.PathLike) or None, "
                                 f"got {type(out_dir).__name__} {out_dir!r}")
    for name, value in flags.items():
        optional = name in ("hourly_vehicles", "progress")
        if not (isinstance(value, bool | np.bool_) or (optional and value is None)):
            allowed = "True, False or None" if optional else "True or False"
            raise FleetsimInputError(f"{name}: must be {allowed}, got {value!r}")


def _run(scenario, out_dir, force, engine, hourly_vehicles, chunk_size, figures, progress,
         workers, scheduler, plotter) -> RunResult:
    from fleetsim.analysis.report import analyse, write_traces  # heavy (scipy): after validation

    engine, chunk_size = check_run_options(scenario, engine, chunk_size, workers, scheduler)
    if hourly_vehicles is None:
        hourly_vehicles = scenario.output.hourly_vehicles
    if hourly_vehicles and engine == "dask":
        raise FleetsimInputError("--hourly-vehicles: not available with --engine dask; "
                                 "use the vectorized or agents engine")
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix=f"fleetsim-{scenario.name}-")
        out_dir = Path(tmp.name) / scenario.name
    out_dir = Path(out_dir)
    protect = protected_paths(scenario)
    check_target(out_dir, force, protect)
    t0 = time.perf_counter()
    plan, timeline = preflight(scenario)
    writer = RunWriter(out_dir, force=force, scenario_sha256=scenario.sha256, protect=protect)
    # Started now (unless the caller did, earlier) so that matplotlib loads on the other core
    # while the fleet steps.
    if not figures and plotter is not None:
        plotter.kill()
        plotter = None
    elif figures and plotter is None:
        plotter = PlotProcess()
    try:
        totals = [GroupTotals(g.name) for g in scenario.groups]
        kept = None if engine == "dask" else CurveColumns(plan.n_vehicles)
        bar = Progress(plan.n_vehicles * timeline.n_steps, f"{scenario.name}", enabled=progress)
        if engine == "dask":
            from fleetsim.engine.dask_engine import run_chunks_on_dask

            for summary in run_chunks_on_dask(plan, timeline, chunk_size, writer.tmp,
                                              workers=workers, scheduler=scheduler):
                totals[summary.group_index].add(summary)
                bar.advance(summary.n_vehicles * timeline.n_steps)
        else:
            for gi, chunk, events in prepared_chunks(scenario, plan, timeline, chunk_size):
                sink = HourlyVehicleSink(writer, chunk, timeline) if hourly_vehicles else None
                res = step_chunk(scenario, chunk, timeline, engine, sink, events)
                if sink is not None:
                    sink.flush()
                # Laid out on the I/O thread (the transposes are a fifth of a chunk's time on
                # this one); nothing here changes the chunk or its results afterwards.
                writer.append("vehicles", partial(vehicle_rows, chunk, activity.describe(
                    scenario), scenario.groups[gi].moves))
                writer.append("vehicle_daily", partial(daily_rows, chunk, res, timeline.n_days,
                                                       events))
                totals[gi].add(summarize(chunk, res, events))
                kept.keep(chunk)
                bar.advance(len(chunk) * timeline.n_steps)
                del chunk, res, events
        bar.close()
        check_initial_load(scenario, max(t.max_effective_capacity_g for t in totals))
        # The I/O thread finishes the vehicle files while the analysis computes from the totals
        # and the kept curve columns; what reads the files back waits for them.
        writer.close_streams(wait=False)
        t_sim = time.perf_counter() - t0
        # Each figure is drawn as soon as its tables are written: the traces' while the
        # analysis runs, the others after it.
        write_traces(scenario, timeline, totals, writer)
        if plotter is not None:
            plotter.draw(writer.tmp, EARLY_FIGURES)
        summary = analyse(scenario, timeline, totals, writer, kept)
        if plotter is not None:
            plotter.draw(writer.tmp, [n for n in FIGURE_NAMES if n not in EARLY_FIGURES])
            plotter.wait()
        manifest = _manifest(scenario, engine, chunk_size, hourly_vehicles, plan, timeline,
                             t_sim, time.perf_counter() - t0)
        path = writer.commit(manifest)
    except BaseException as exc:
        with hold_signals(deliver=False):  # cleanup, once started, is not interrupted
            if plotter is not None:
                plotter.kill()
            note_left(exc, writer.abort())
        if isinstance(exc, OSError):
            raise writer.os_error(exc) from None
        raise
    return RunResult(path=path, scenario=scenario, summary=summary, _tmp=tmp)


def _manifest(scenario, engine, chunk_size, hourly_vehicles, plan, timeline, t_sim, t_total):
    deps = {}
    for dist in ("simpy", "numpy", "pandas", "scipy", "pyarrow", "matplotlib", "numba",
                 "dask", "distributed"):
        try:
            deps[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            deps[dist] = None
    resolved = dataclasses.asdict(scenario)
    resolved.pop("source_text")
    return {
        "fleetsim_version": __version__,
        "python": platform.python_version(),
        "dependencies": deps,
        "scenario_name": scenario.name,
        "scenario_sha256": scenario.sha256,
        "scenario": resolved,
        "scenario_toml": scenario.source_text,
        "seed": scenario.seed,
        "engine": engine,
        "chunk_size": chunk_size,
        "hourly_vehicles": hourly_vehicles,
        "vehicles": plan.n_vehicles,
        "park_hours": timeline.n_steps,
        "days": timeline.n_days,
        "aggregate_convention": scenario.aggregate.convention,
        "bootstrap": scenario.analysis.bootstrap,
        "activity": activity.describe(scenario),
        "purge_time_constant_min": (scenario.activity.purge_time_constant_min
                                    if scenario.activity else None),
        "backpurge_rule": timeline.backpurge_rule,
        "backpurge_reference_drop_f": scenario.canister.backpurge_reference_drop_f,
        "backpurge_daily_drop_f": [round(float(v), 6) for v in timeline.day_drop_f],
        "seconds": {"simulation": round(t_sim, 3), "total": round(t_total, 3)},
    }
