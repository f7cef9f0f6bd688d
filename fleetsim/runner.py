"""One scenario, one run: build the fleet chunk by chunk, step it, analyse, write the folder.

The run streams vehicle rows to Parquet as chunks finish (memory is bounded by the chunk size),
keeps per-group weighted hourly sums, a trace sample and (for fleets up to
``analysis.curves.KEEP_VEHICLES``) the curve columns, then computes the curves, fits, the
aggregate method and the comparison from those, and renames the finished folder into place.
With the curve columns kept, each group's analysis starts as soon as its last chunk is stepped
(:class:`fleetsim.analysis.report.Analysis`), its fits on the fit process while the next groups
step; the rest follows the last group.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import re
import tempfile
import time
from dataclasses import dataclass
from functools import partial
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from fleetsim import activity
from fleetsim.analysis.curves import CurveColumns
from fleetsim.config import ENGINES, Scenario
from fleetsim.engine.chunks import prepared_chunks, step_chunk
from fleetsim.engine.results import snap_chunk_size
from fleetsim.engine.summary import GroupTotals, summarize
from fleetsim.engine.timeline import Timeline, build_timeline
from fleetsim.errors import FleetsimInputError, FleetsimTypeError, check_type, warn
from fleetsim.figures import FigureOutput, FigureWorker, check_figure_output, figures_of
from fleetsim.fleet import FleetPlan, plan_fleet
from fleetsim.io.folders import hold_signals, note_left
from fleetsim.io.report import write_fleet_tables, write_group_tables, write_traces
from fleetsim.io.rows import HourlyVehicleSink, daily_rows, vehicle_rows, write_chunk_parts
from fleetsim.io.writer import RunWriter, check_target
from fleetsim.progress import Progress
from fleetsim.version import __version__

SAMPLING_CHECK_CHUNK = 1 << 20


@dataclass
class RunResult:
    """A finished run: its folder and its tables (read from the Parquet files when asked)."""

    path: Path
    scenario: Scenario
    summary: pd.DataFrame
    _tmp: tempfile.TemporaryDirectory | None = None

    def table(self, name: str) -> pd.DataFrame:
        """A result table; the dask engine writes the vehicle tables as folders of parts."""
        folder = Path(self.path).absolute()  # pandas would read "~" as the home folder
        path = folder / f"{name}.parquet"
        return pd.read_parquet(path if path.exists() else folder / name)

    vehicles = property(lambda self: self.table("vehicles"))
    vehicle_daily = property(lambda self: self.table("vehicle_daily"))
    fleet_hourly = property(lambda self: self.table("fleet_hourly"))
    curves = property(lambda self: self.table("curves"))
    fits = property(lambda self: self.table("fits"))
    comparison = property(lambda self: self.table("comparison"))
    traces = property(lambda self: self.table("traces"))
    def _inventory(self, name: str) -> pd.DataFrame | None:
        if not (Path(self.path).absolute() / f"{name}.parquet").exists():
            return None
        return self.table(name)

    #: kg per day of the groups that give a population (``totals.parquet``), or None when no
    #: group of the run gives one (there is no inventory without a population)
    totals = property(lambda self: self._inventory("totals"))
    #: the same by model year, fuel type and method (kg/day), and per month (kg/month)
    inventory = property(lambda self: self._inventory("inventory"))
    inventory_monthly = property(lambda self: self._inventory("inventory_monthly"))
    #: MOVES' movesOutput rows (``moves_output.parquet``), or None: the run has no MOVES model
    #: year of known population
    moves_output = property(lambda self: self._inventory("moves_output"))

    average_vehicles = property(lambda self: self.table("average_vehicles"))

    @property
    def manifest(self) -> dict:
        return json.loads((self.path / "manifest.json").read_text())

    def __repr__(self) -> str:
        return (f"RunResult(path={str(self.path)!r}, scenario={self.scenario.name!r}, "
                f"groups={len(self.summary)}, vehicles={int(self.summary['vehicles'].sum()):,})")


def default_out_dir(scenario: Scenario) -> Path:
    return Path("outputs") / scenario.name


def protected_paths(scenario: Scenario) -> list[Path]:
    """The user's own files a run reads: never inside a folder it may replace."""
    return [p for p in (scenario.path, *(g.table for g in scenario.groups)) if p is not None]


#: A Dask scheduler's address: a protocol (tcp, tls, ws, wss, ucx; tcp if none), a host (a
#: name, an IPv4 address or an IPv6 one in brackets) and a port; or inproc://NAME.
SCHEDULER_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ws|wss|ucx)://)?(?:[A-Za-z0-9_.-]+|\[[0-9A-Fa-f:.]+\])"
                               r":(?:6553[0-5]|655[0-2]\d|65[0-4]\d\d|6[0-4]\d{3}|[1-5]?\d{1,4})\Z"
                               r"|^inproc://\S+\Z")


def check_run_options(scenario: Scenario, engine, chunk_size, workers, scheduler):
    """The run's engine and chunk size, after refusing options that would do nothing."""
    engine = engine or scenario.engine
    if engine not in ENGINES:
        raise FleetsimInputError(f"engine (--engine): must be one of {', '.join(ENGINES)}, "
                                 f"got {engine!r}")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(
            chunk_size, int | np.integer) or chunk_size < 1):
        raise FleetsimInputError(f"chunk_size (--chunk-size): must be a whole number >= 1, "
                                 f"got {chunk_size!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(
            workers, int | np.integer) or workers < 1):
        raise FleetsimInputError(f"workers (--workers): must be a whole number >= 1, "
                                 f"got {workers!r}")
    if scheduler is not None and (not isinstance(scheduler, str)
                                  or not SCHEDULER_ADDRESS.match(scheduler)):
        raise FleetsimTypeError(f"scheduler (--scheduler): must be a Dask scheduler's address "
                                f"such as 'tcp://host:8786', got {scheduler!r}")
    for name, value in (("workers", workers), ("scheduler", scheduler)):
        if value is not None and engine != "dask":
            raise FleetsimInputError(f"{name} (--{name}): only used with --engine dask "
                                     f"(this run's engine is {engine!r})")
    if workers is not None and scheduler is not None:
        raise FleetsimInputError("workers (--workers): give --workers (a local cluster) or "
                                 "--scheduler (an existing one), not both")
    return engine, snap_chunk_size(chunk_size or scenario.chunk_size)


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


def keyword_options(cls, options: dict, function: str):
    """``cls(**options)``, refusing a keyword ``cls`` has no field for as Python refuses an
    unknown keyword argument (a TypeError naming it)."""
    unknown = sorted(set(options) - {f.name for f in dataclasses.fields(cls)})
    if unknown:
        raise TypeError(f"{function}() got an unexpected keyword argument {unknown[0]!r}")
    return cls(**options)


@dataclass(frozen=True)
class RunArguments:
    """The keyword arguments of :func:`run`, with their defaults.

    Parameters
    ----------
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
    plotter : FigureWorker, optional
        A figure process already started (the ``fleetsim run`` command starts one before its
        own imports); the run takes it over. Default: one is started here when ``figures``.
    figure_formats : str or sequence of str, optional
        The figures' formats: ``"png"`` (default), ``"pdf"``, ``"svg"``, or several
        (``"png,pdf"``); PDF and SVG are vector, for papers.
    dpi : int, optional
        The PNGs' resolution [dots per inch], 50–1200 (default 110; 300 for print).
    model_year_day : {"last", "all"} or int, optional
        The day(s) ``model_years.png`` draws: the run's last (default), every one, or day N.
    """

    force: bool = False
    engine: str | None = None
    hourly_vehicles: bool | None = None
    chunk_size: int | None = None
    figures: bool = True
    progress: bool | None = None
    workers: int | None = None
    scheduler: str | None = None
    plotter: FigureWorker | None = None
    figure_formats: object = None
    dpi: int | None = None
    model_year_day: object = "last"


def run(scenario: Scenario, out_dir=None, **options) -> RunResult:
    """Run a scenario and write its folder.

    Parameters
    ----------
    scenario : Scenario
        From :func:`fleetsim.load_scenario`.
    out_dir : path, optional
        The run folder. ``None`` writes into a temporary folder that lives as long as the result.
    **options
        Keyword-only, the fields of :class:`RunArguments`: ``force``, ``engine``,
        ``hourly_vehicles``, ``chunk_size``, ``figures``, ``progress``, ``workers``,
        ``scheduler``, ``plotter``, ``figure_formats``, ``dpi``, ``model_year_day``; an unknown
        one is a TypeError.

    Returns
    -------
    RunResult
    """
    plotter = options.get("plotter")
    try:
        a = keyword_options(RunArguments, options, "run")
        check_api_arguments(scenario, out_dir, force=a.force, hourly_vehicles=a.hourly_vehicles,
                            figures=a.figures, progress=a.progress)
        tmp = None
        if out_dir is None:  # a temporary folder that lives as long as the result
            tmp = tempfile.TemporaryDirectory(prefix=f"fleetsim-{scenario.name}-")
            out_dir = Path(tmp.name) / scenario.name
        opts = dataclasses.replace(_options(scenario, Path(out_dir), a),
                                   figure_output=check_figure_output(
                                       a.figure_formats, a.dpi, a.model_year_day,
                                       days=scenario.n_days))
        return _run(scenario, opts, plotter, tmp)
    except BaseException:
        if plotter is not None:  # taken over: a run that fails, even before it starts, stops it
            plotter.kill()
        raise


def open_run(path) -> RunResult:
    """The result of a finished run, from its folder: the object :func:`run` returned.

    Parameters
    ----------
    path : path
        A run folder written by ``fleetsim run`` or :func:`run`.

    Returns
    -------
    RunResult
        Its scenario is rebuilt from the TOML the manifest holds (its tables, if any, must
        still be where the run read them); its tables are read from the folder when asked.
    """
    from fleetsim.scenario import parse_scenario

    check_type("path", path, (str, os.PathLike), "the path of a run folder (str or os.PathLike)")
    path = Path(path)
    manifest = path.absolute() / "manifest.json"
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise FleetsimInputError(f"path: {path} is not a fleetsim run folder (its manifest.json: "
                                 f"{getattr(exc, 'strerror', None) or exc})") from None
    if "sweep" in data:
        raise FleetsimInputError(f"path: {path} is a sweep folder; open one of its points "
                                 f"(open_run('{path}/runs/point-000'))")
    if not isinstance(data, dict) or "scenario_toml" not in data or "summary" not in data:
        raise FleetsimInputError(f"path: {path}: its manifest.json has no scenario or summary "
                                 "(written by another program or an earlier fleetsim; rerun "
                                 "the scenario)")
    base = Path((data.get("scenario") or {}).get("base_dir") or path)
    scenario = parse_scenario(data["scenario_toml"], base_dir=base)
    origin = (data.get("scenario") or {}).get("path")
    if origin:
        scenario = dataclasses.replace(scenario, path=Path(origin))
    # JSON's null is a missing number (a method the run has not): NaN, as run() gave it.
    summary = pd.DataFrame(data["summary"]).fillna(np.nan).infer_objects()
    return RunResult(path=path, scenario=scenario, summary=summary)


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


@dataclass(frozen=True)
class RunOptions:
    """How one run is carried out, once checked (:func:`run` documents each)."""

    out_dir: Path
    force: bool
    engine: str
    chunk_size: int
    hourly_vehicles: bool
    figures: bool
    progress: bool | None
    workers: int | None
    scheduler: str | None
    figure_output: FigureOutput = FigureOutput()


#: A run of this many groups or more draws its figures on two workers (FigureWorker.widen): its
#: figures take longer than a second import of matplotlib (benchmarks/README.md).
WIDE_FIGURE_GROUPS = 8


def _run(scenario: Scenario, opts: RunOptions, plotter: FigureWorker | None, tmp) -> RunResult:
    """The run's story: check, plan, step every chunk, analyse, write, commit."""
    # heavy (scipy): after validation
    from fleetsim.analysis.report import Analysis, start_fits, traces_table

    protect = protected_paths(scenario)
    check_target(opts.out_dir, opts.force, protect)
    t0 = time.perf_counter()
    plan, timeline = preflight(scenario)
    writer = RunWriter(opts.out_dir, force=opts.force, scenario_sha256=scenario.sha256,
                       protect=protect)
    # Started now (unless the caller did, earlier) so that matplotlib loads on the other core
    # while the fleet steps.
    if not opts.figures and plotter is not None:
        plotter.kill()
        plotter = None
    elif opts.figures and plotter is None:
        plotter = FigureWorker()
    if plotter is not None and len(scenario.groups) >= WIDE_FIGURE_GROUPS:
        plotter.widen()  # before any thread of the run's: a fork is safe now
    analysis = None
    try:
        # Started now, like the figures, so a fit process imports while the fleet steps; each
        # group's analysis starts as soon as the group is stepped.
        analysis = Analysis(scenario, timeline, writer.finished_files, start_fits(scenario))
        totals, kept = _simulate(scenario, plan, timeline, writer, opts, analysis.start)
        check_initial_load(scenario, max(t.max_effective_capacity_g for t in totals))
        # The I/O thread finishes the vehicle files while the analysis computes from the totals
        # and the kept curve columns; what reads the files back waits for them.
        writer.close_streams(wait=False)
        t_sim = time.perf_counter() - t0
        # Each figure is asked for as soon as its tables are written: the traces' while the
        # analysis finishes, the curves' while the fleet's tables are made, then the rest.
        written, asked = ["traces"], []

        def draw_ready(tables: list[str]) -> None:
            written.extend(tables)
            if plotter is not None and (ready := figures_of(written, asked)):
                plotter.draw(writer.tmp, ready, opts.figure_output)
                asked.extend(ready)

        write_traces(writer, traces_table(scenario, timeline, totals))
        draw_ready([])
        report = analysis.finish(totals, kept, lambda groups: draw_ready(
            write_group_tables(writer, groups)))
        draw_ready(write_fleet_tables(writer, report))
        t_analysis = time.perf_counter() - t0 - t_sim
        if plotter is not None:
            plotter.wait()
        t_total = time.perf_counter() - t0
        manifest = _manifest(scenario, opts, plan, timeline, {
            "simulation": t_sim, "analysis": t_analysis,
            "figures": t_total - t_sim - t_analysis, "total": t_total})
        # The run's summary rows, so open_run() gives back what run() returned.
        manifest["summary"] = json.loads(report.summary.to_json(orient="records"))
        path = writer.commit(manifest)
    except BaseException as exc:
        with hold_signals(deliver=False):  # cleanup, once started, is not interrupted
            if plotter is not None:
                plotter.kill()
            if analysis is not None:  # killed already if it failed itself; again is harmless
                analysis.kill()
            note_left(exc, writer.abort())
        if isinstance(exc, OSError):
            raise writer.os_error(exc) from None
        raise
    return RunResult(path=path, scenario=scenario, summary=report.summary, _tmp=tmp)


def _options(scenario, out_dir: Path, a: RunArguments) -> RunOptions:
    engine, chunk_size = check_run_options(scenario, a.engine, a.chunk_size, a.workers,
                                           a.scheduler)
    hourly_vehicles = a.hourly_vehicles
    if hourly_vehicles is None:
        hourly_vehicles = scenario.output.hourly_vehicles
    if hourly_vehicles and engine == "dask":
        raise FleetsimInputError("--hourly-vehicles: not available with --engine dask; "
                                 "use the vectorized or agents engine")
    return RunOptions(out_dir, a.force, engine, chunk_size, bool(hourly_vehicles), a.figures,
                      a.progress, a.workers, a.scheduler)


def _simulate(scenario, plan, timeline, writer, opts: RunOptions, on_group=None):
    """Step every chunk (here, or as Dask tasks), streaming the vehicle rows to the writer;
    return the group totals and the kept curve columns (None on Dask).

    ``on_group(gi, totals, curve_columns)`` is called once group ``gi``'s last chunk is
    stepped, before the next group's first, when the run keeps the curve columns (so what it
    starts reads no file still being written); the last group's is the caller's to start."""
    totals = [GroupTotals(g.name) for g in scenario.groups]
    bar = Progress(plan.n_vehicles * timeline.n_steps, f"{scenario.name}",
                   enabled=opts.progress)
    if opts.engine == "dask":
        from fleetsim.engine.dask_engine import run_chunks_on_dask

        write = partial(write_chunk_parts, str(writer.tmp), scenario, timeline.n_days)
        for summary in run_chunks_on_dask(plan, timeline, opts.chunk_size, write,
                                          workers=opts.workers, scheduler=opts.scheduler):
            totals[summary.group_index].add(summary)
            bar.advance(summary.n_vehicles * timeline.n_steps)
        bar.close()
        return totals, None
    kept = CurveColumns(plan.n_vehicles)
    early = on_group is not None and kept.parts is not None
    previous = None
    for gi, chunk, events in prepared_chunks(scenario, plan, timeline, opts.chunk_size,
                                             opts.engine):
        if early and previous is not None and gi != previous:  # chunks come group by group
            on_group(previous, totals[previous], kept)
        previous = gi
        sink = HourlyVehicleSink(writer, chunk, timeline) if opts.hourly_vehicles else None
        ticked = [0]  # vehicle-steps the stepper reported as it went (the agents do)

        def tick(n, ticked=ticked):
            bar.advance(n)
            ticked[0] += n

        res = step_chunk(scenario, chunk, timeline, opts.engine, sink, events, on_step=tick)
        if sink is not None:
            sink.flush()
        # Laid out on the I/O thread; nothing here changes the chunk or its results afterwards.
        writer.append("vehicles", partial(vehicle_rows, chunk, activity.describe(scenario),
                                          scenario.groups[gi].moves))
        writer.append("vehicle_daily", partial(daily_rows, chunk, res, timeline.n_days, events))
        totals[gi].add(summarize(chunk, res, events))
        kept.keep(chunk)
        bar.advance(len(chunk) * timeline.n_steps - ticked[0])
        del chunk, res, events
    bar.close()
    return totals, kept


def _soak_chain(scenario) -> dict | None:
    """MOVES' soak chain by dayID (``source = "moves-sample"``; activity.py), for the manifest."""
    if scenario.activity is None or scenario.activity.source != "moves-sample":
        return None
    from fleetsim.moves.sample_days import MOVES_WEEKDAY, MOVES_WEEKEND, soak_chain

    return {str(d): soak_chain(d).as_dict() for d in (MOVES_WEEKDAY, MOVES_WEEKEND)}


def _manifest(scenario, opts: RunOptions, plan, timeline, seconds: dict) -> dict:
    deps = {}
    for dist in ("simpy", "numpy", "pandas", "scipy", "pyarrow", "matplotlib", "numba",
                 "dask", "distributed"):
        try:
            deps[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            deps[dist] = None
    resolved = dataclasses.asdict(scenario)
    resolved.pop("source_text")
    chain = _soak_chain(scenario)
    return {
        "fleetsim_version": __version__,
        "python": platform.python_version(),
        "dependencies": deps,
        "scenario_name": scenario.name,
        "scenario_sha256": scenario.sha256,
        "scenario": resolved,
        "scenario_toml": scenario.source_text,
        "seed": scenario.seed,
        "engine": opts.engine,
        "chunk_size": opts.chunk_size,
        "hourly_vehicles": opts.hourly_vehicles,
        "vehicles": plan.n_vehicles,
        "group_vehicles": {g.name: int(n) for g, n in zip(scenario.groups, plan.sizes)},
        "park_hours": timeline.n_steps,
        "days": timeline.n_days,
        "aggregate_convention": scenario.aggregate.convention,
        "moves_database": scenario.moves_database,
        "moves_inputs": dict(scenario.moves_inputs),
        "bootstrap": scenario.analysis.bootstrap,
        "activity": activity.describe(scenario),
        "purge_time_constant_min": (scenario.activity.purge_time_constant_min
                                    if scenario.activity else None),
        "soak_chain": chain,
        "soak_spin_up_days": scenario.activity.spin_up_days if chain else None,
        "backpurge_rule": timeline.backpurge_rule,
        "backpurge_reference_drop_f": scenario.canister.backpurge_reference_drop_f,
        "backpurge_daily_drop_f": [round(float(v), 6) for v in timeline.day_drop_f],
        # From the run's start: stepping the fleet (with each group's analysis as it is
        # stepped), then the rest of the analysis and its tables, then the figures' wait.
        "seconds": {k: round(v, 3) for k, v in seconds.items()},
    }
