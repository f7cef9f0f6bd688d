"""Scenario sweeps: one base scenario, a grid or a list of overrides, one run per point.

A sweep file (documented in scenarios/README.md)::

    [sweep]
    name = "rvp-temperature"
    base = "../moves-ld-2010-5day.toml"   # relative to the sweep file
    mode = "grid"                          # every combination of [grid]; or "list": [[points]]

    [set]                                  # overrides applied to every point
    "groups[0].vehicles" = 2000

    [grid]
    "fuel.rvp_psi" = [7.0, 9.0, 11.5]
    "environment.diurnal.max_f" = [86.0, 96.0, 106.0]

Override keys are the scenario's key paths (``table.key``, ``groups[i].key``). Every point is
validated as a scenario of its own, so a bad override gets the scenario's one-line error. The
sweep folder holds each point's run (``runs/point-NNN/``), ``daily/`` — one Parquet dataset of
the points' per-group daily comparison rows, partitioned by ``point=NNN`` and carrying the
override values as columns — and ``summary.parquet``.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import re
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

from fleetsim.errors import FleetsimInputError, check_type, input_file
from fleetsim.interrupts import Committed, Interrupted
from fleetsim.io.folders import note_left
from fleetsim.io.schema import sweep_table
from fleetsim.io.writer import RunWriter, check_target
from fleetsim.moves.fleet import is_model_year_group
from fleetsim.progress import Progress
from fleetsim.scenario import NAME_PATTERN, _Table, read_toml, scenario_from_data
from fleetsim.summary_text import METHODS, fleet_row_names

_STEP = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?\Z")


@dataclass(frozen=True)
class SweepResult:
    path: Path
    summary: pd.DataFrame
    fleet: pd.DataFrame | None = None  # per point: the fleet's TVV by method (fleet_totals)

    def describe(self) -> str:
        """The sweep's table: a row per point and group, or, for fleets of MOVES model years,
        a row per point of the fleet's TVV per vehicle over the run by method (its model years
        are in summary.parquet), so the table fits a screen."""
        fmt = {"index": False, "float_format": lambda v: f"{v:,.3f}"}
        if self.fleet is not None and self.summary.group.map(is_model_year_group).any():
            fleet = self.fleet.dropna(axis=1, how="all").rename(columns=METHODS)
            lead = ["point", *[c for c in fleet.columns
                               if c not in METHODS.values() and c != "point"]]
            table = fleet[lead + [c for c in fleet.columns if c not in lead]].to_string(**fmt)
            return (f"The fleet's TVV per vehicle over the run [g] (each model year: "
                    f"summary.parquet):\n{table}\n\nWrote {self.path}")
        cols = [c for c in self.summary.dropna(axis=1, how="all").columns
                if c not in ("aggregate_fit_tvv_g",)]
        return f"{self.summary[cols].to_string(**fmt)}\n\nWrote {self.path}"


def fleet_totals(comparison: pd.DataFrame, groups) -> pd.DataFrame:
    """The fleet's TVV per vehicle over the run by method, from the row that stands for the
    whole fleet (:func:`fleetsim.summary_text.fleet_row_names`, the summary's rule; ``groups``
    the scenario's)."""
    group = fleet_row_names(set(comparison.group), [(g.name, g.parent) for g in groups])[0]
    mine = comparison[comparison.group == group]
    cols = list(METHODS)
    return pd.DataFrame([mine[cols].sum(min_count=1).to_dict()])


def column_name(path: str) -> str:
    """An override path as a column name: ``fuel.rvp_psi`` -> ``fuel__rvp_psi``."""
    return re.sub(r"[^A-Za-z0-9_]+", "__", path).strip("_")


def apply_override(data: dict, path: str, value, where: str) -> None:
    """Set ``path`` (``a.b``, ``groups[0].c``) in parsed scenario data."""
    steps = path.split(".")
    node = data
    for depth, step in enumerate(steps):
        m = _STEP.match(step)
        if not m:
            raise FleetsimInputError(f"{where}: not a key path like 'fuel.rvp_psi' or "
                                     "'groups[0].canister_g'")
        key, index = m.group(1), m.group(2)
        last = depth == len(steps) - 1
        if index is None:
            if last:
                node[key] = value
                return
            node = node.setdefault(key, {})
        else:
            items = node.get(key)
            if not isinstance(items, list) or int(index) >= len(items):
                n = len(items) if isinstance(items, list) else 0
                noun = key[:-1] if n == 1 and key.endswith("s") else key  # "1 group"
                raise FleetsimInputError(f"{where}: the base has {n} {noun} (indices from 0)")
            if last:
                items[int(index)] = value
                return
            node = items[int(index)]
        if not isinstance(node, dict):
            raise FleetsimInputError(f"{where}: {step} is not a table")


def load_sweep(path) -> tuple[str, Path, list[dict], dict, str, str]:
    """Read a sweep file: (name, base path, points, fixed overrides, base text, sweep text)."""
    check_type("sweep", path, (str, os.PathLike), "the path of a sweep file (str or "
               "os.PathLike)")
    path = input_file("sweep", path)  # a file: a named pipe or a folder is refused, not read
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise FleetsimInputError(f"sweep: cannot read {path}: {exc}") from None
    data = read_toml(text, "sweep")
    if "sweep" not in data and ("scenario" in data or "groups" in data):
        raise FleetsimInputError(f"{path} is a scenario file (it has no [sweep]); run it with "
                                 f"`fleetsim run {path}`")
    top = _Table(data, "")
    s = _Table(top.raw("sweep", {}), "sweep")
    s.expect(("name", "base", "mode", "description"))
    top.expect(("sweep", "set", "grid", "points"))
    name = s.string("name", None)
    if name is None:
        raise s.required("name", "letters, digits, '-' and '_'")
    if not NAME_PATTERN.match(name):
        raise FleetsimInputError(f"sweep.name: required, letters, digits, '-' and '_', "
                                 f"got {name!r}")
    base = s.string("base", None)
    if base is None:
        raise s.required("base", "the base scenario file")
    base_path = input_file("sweep.base", path.parent / base, written=base,
                           hint=" (paths are relative to the sweep file)")
    mode = s.string("mode", "grid", choices=("grid", "list"))
    s.string("description", "")
    s.finish()
    fixed = top.raw("set", {})
    if not isinstance(fixed, dict):
        raise FleetsimInputError("set: must be a table of key path = value")
    check_distinct_keys(fixed, "set")
    if mode == "grid":
        grid = top.raw("grid", None)
        if not isinstance(grid, dict) or not grid:
            raise FleetsimInputError("grid: required in grid mode, a table of key path = "
                                     "[values]")
        for key, values in grid.items():
            if not isinstance(values, list) or not values:
                raise FleetsimInputError(f"grid.{key!r}: must be a non-empty list of values")
        sizes = [len(v) for v in grid.values()]
        check_point_count("grid", math.prod(sizes), " × ".join(map(str, sizes)))
        check_distinct_keys(grid, "grid")
        keys = list(grid)
        points = [dict(zip(keys, combo)) for combo in itertools.product(*grid.values())]
    else:
        raw = top.raw("points", None)
        if not isinstance(raw, list) or not raw or not all(isinstance(p, dict) for p in raw):
            raise FleetsimInputError("points: required in list mode, an array of [[points]] "
                                     "tables")
        check_point_count("points", len(raw), "[[points]] tables")
        for i, point in enumerate(raw):
            check_distinct_keys(point, f"points[{i}]")
        points = raw
    top.finish()
    return name, base_path, points, fixed, base_path.read_text(encoding="utf-8"), text


def _leaf_paths(key: str, value) -> list[str]:
    """The key paths a key of an override table sets: a table's value sets each of its keys."""
    path = ".".join(step.strip() for step in key.split("."))
    if isinstance(value, dict) and value:
        return [p for k, v in value.items() for p in _leaf_paths(f"{path}.{k}", v)]
    return [path]


def check_distinct_keys(table: dict, where: str) -> None:
    """Refuse an override table that sets one key twice (``"fuel.rvp_psi" = 7`` beside
    ``fuel = { rvp_psi = 11 }``): which value a run took would depend on the order."""
    seen: dict[str, str] = {}
    for key, value in table.items():
        for path in _leaf_paths(key, value):
            for other, by in seen.items():
                if path == other or path.startswith(other + ".") or other.startswith(path + "."):
                    raise FleetsimInputError(f"{where}: {key!r} sets {path!r}, which {by!r} sets "
                                             "too; give each key once")
            seen[path] = key


#: The most points one sweep may run: each is a run folder of its own. Counted from the grid's
#: list lengths before any point is made, so a huge grid is refused at once.
MAX_POINTS = 1000


def check_point_count(key: str, n: int, how: str) -> None:
    if n > MAX_POINTS:
        raise FleetsimInputError(f"{key}: {n:,} points ({how}); a sweep runs at most "
                                 f"{MAX_POINTS:,} points: split it into several sweeps")


def point_scenarios(sweep_path):
    """Each point's validated scenario and its overrides."""
    name, base_path, points, fixed, base_text, _ = load_sweep(sweep_path)
    base = read_toml(base_text, "sweep.base")
    out = []
    for i, overrides in enumerate(points):
        data = copy.deepcopy(base)
        for key, value in fixed.items():
            apply_override(data, key, value, f"set.{key!r}")
        for key, value in overrides.items():
            apply_override(data, key, value, f"point {i}: {key!r}")
        data.setdefault("scenario", {})["name"] = f"{name}-p{i:03d}"
        source = (base_text + "\n# fleetsim sweep point\n# "
                  + json.dumps({"set": fixed, "point": overrides}, sort_keys=True) + "\n")
        try:
            scenario = scenario_from_data(data, source, base_path.parent)
        except FleetsimInputError as exc:
            raise FleetsimInputError(f"sweep point {i} {json.dumps(overrides)}: {exc}") from None
        out.append((scenario, overrides))
    return name, out


@contextmanager
def _shared_cluster(workers, scheduler):
    """The scheduler's address: ``scheduler``, else one local cluster's for the whole sweep."""
    if scheduler:
        yield scheduler
        return
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:
        yield cluster.scheduler_address


@dataclass(frozen=True)
class SweepArguments:
    """The keyword arguments of :func:`run_sweep_file`, with their defaults.

    Parameters
    ----------
    out : path, optional
        The sweep's folder (default ``outputs/<sweep name>``).
    force : bool
        Replace an existing folder.
    engine : {"vectorized", "agents", "dask"}, optional
        Overrides every point's engine.
    workers, scheduler
        For ``engine="dask"``: the local cluster's size (one cluster for the whole sweep),
        or the address of an existing scheduler.
    figures : bool
        Draw each point's figures and the sweep's own.
    figure_formats, dpi, model_year_day
        As :func:`fleetsim.runner.run` takes them.
    """

    out: object = None
    force: bool = False
    engine: str | None = None
    workers: int | None = None
    scheduler: str | None = None
    figures: bool = True
    figure_formats: object = None
    dpi: int | None = None
    model_year_day: object = "last"


def run_sweep_file(sweep_path, **options) -> SweepResult:
    """Run every point of a sweep and collect the results (see the module docstring).

    Parameters
    ----------
    sweep_path : path
        The sweep file.
    **options
        Keyword-only, the fields of :class:`SweepArguments`: ``out``, ``force``, ``engine``,
        ``workers``, ``scheduler``, ``figures``, ``figure_formats``, ``dpi``,
        ``model_year_day``.

    Returns
    -------
    SweepResult
    """
    from fleetsim.figures import check_figure_output
    from fleetsim.runner import check_run_options, keyword_options, protected_paths

    a = keyword_options(SweepArguments, options, "run_sweep_file")
    output = check_figure_output(a.figure_formats, a.dpi, a.model_year_day)
    name, points = point_scenarios(sweep_path)
    for scenario, _ in points:
        check_run_options(scenario, a.engine, None, a.workers, a.scheduler)
    out = Path(a.out) if a.out else Path("outputs") / name
    protect = [Path(sweep_path), *protected_paths(points[0][0])]
    check_target(out, a.force, protect)
    writer = RunWriter(out, force=a.force, scenario_sha256="", protect=protect)
    bar = None
    try:
        # One bar for the sweep: points done, the current one, the time left (each point's
        # own bar would only flash by).
        bar = Progress(len(points), f"{name}", delay_s=0.0, unit="point")
        rows, fleet_rows, point_columns = _run_points(name, points, writer, a, output, bar)
        bar.close()
        summary = pd.concat(rows, ignore_index=True)
        lead = ["point", *[c for c in rows[0].columns if c not in point_columns
                           and c != "point"]]
        summary = summary[lead + [c for c in summary.columns if c not in lead]]
        keys = {column_name(k): k for k in points[-1][1]}
        pq.write_table(sweep_table(summary, "sweep_summary", keys),
                       writer.tmp / "summary.parquet")
        if a.figures:
            from fleetsim.plot import figure_output
            from fleetsim.sweep_plot import plot_sweep

            (writer.tmp / "figures").mkdir()
            with figure_output(output):
                plot_sweep(pd.concat(fleet_rows, ignore_index=True),
                           [column_name(k) for k in points[0][1]],
                           writer.tmp / "figures" / "sweep.png")
        path = writer.commit({"sweep": str(sweep_path), "points": len(points),
                              "engine": a.engine or "scenario's"})
    except BaseException as exc:
        if bar is not None:
            bar.close()
        left = writer.abort()
        if isinstance(exc, Committed) and exc.path != out:
            # A point's folder was complete when the signal came; the sweep's is not.
            exc = Interrupted(exc.signum)
        note_left(exc, left)
        if isinstance(exc, OSError):
            raise writer.os_error(exc) from None
        raise exc
    return SweepResult(path, summary, pd.concat(fleet_rows, ignore_index=True))


def _run_points(name, points, writer, a: SweepArguments, output, bar):
    """Each point run into the sweep's folder (its daily part written as it finishes): the
    points' summary rows and fleet totals, with the point's values as columns, and the
    columns of a point's own summary. Locally one after another; with ``engine = "dask"``
    each point a task of its own on the cluster (:func:`_dask_points`)."""
    done = {}
    if a.engine == "dask":
        results = _dask_points(name, points, writer, a, output, bar)
    else:
        results = ((i, _run_point(scenario, writer.tmp / "runs" / f"point-{i:03d}", a, output))
                   for i, (scenario, _) in _labelled(name, points, bar))
    for i, (summary, comparison) in results:
        columns = summary.columns  # a point's own summary columns (every point has the same)
        scenario, overrides = points[i]
        values = {column_name(k): v for k, v in overrides.items()}
        keys = {column_name(k): k for k in overrides}
        folder = writer.tmp / "daily" / f"point={i:03d}"
        folder.mkdir(parents=True)
        pq.write_table(sweep_table(comparison.assign(**values), "sweep_daily", keys,
                                   base="comparison"), folder / "part-0.parquet")
        done[i] = (summary.assign(point=i, **values),
                   fleet_totals(comparison, scenario.groups).assign(point=i, **values))
        bar.advance(1)
    order = sorted(done)  # the points' order, however the cluster finished them
    return [done[i][0] for i in order], [done[i][1] for i in order], columns


def _labelled(name, points, bar):
    for i, (scenario, overrides) in enumerate(points):
        bar.label(f"{name}: point {i + 1}/{len(points)} {json.dumps(overrides)}")
        yield i, (scenario, overrides)


def _run_point(scenario, folder: Path, a: SweepArguments, output):
    """One point's run into its folder: its summary and comparison tables. The sweep's engine
    where it names a local one; as a Dask task, the scenario's own, and the vectorized stepper
    for a scenario that asks for Dask (the task is already on a worker)."""
    from fleetsim.runner import run

    engine = a.engine
    if a.engine == "dask":
        engine = "vectorized" if scenario.engine == "dask" else None
    result = run(scenario, folder, engine=engine, progress=False, figures=a.figures,
                 workers=None if a.engine == "dask" else a.workers,
                 figure_formats=output.formats, dpi=output.dpi or None,
                 model_year_day=output.model_year_day)
    return result.summary, result.comparison


def _dask_points(name, points, writer, a: SweepArguments, output, bar):
    """Every point a Dask task: simulated, analysed and written into its own run folder on a
    worker (the sweep's folder must be on a file system the workers share: any local cluster,
    or a cluster's shared disk); the sweep's process only gathers each point's tables.

    A local cluster of ``a.workers`` (default 2) single-threaded worker processes, or the
    scheduler at ``a.scheduler``. Yields ``(point, (summary, comparison))`` as points finish.
    """
    from dask.distributed import Client, as_completed

    with _shared_cluster(a.workers, a.scheduler) as address, \
            Client(address, set_as_default=False) as client:
        futures = {client.submit(_run_point, scenario,
                                 (writer.tmp / "runs" / f"point-{i:03d}").resolve(), a, output,
                                 key=f"fleetsim-{name}-point-{i:03d}-{os.getpid()}", pure=False):
                   i for i, (scenario, _) in enumerate(points)}
        bar.label(f"{name}: {len(points)} points on Dask")
        try:
            for future in as_completed(list(futures), loop=client.loop):
                i = futures[future]
                bar.label(f"{name}: point {i + 1}/{len(points)} done on Dask")
                yield i, future.result()
        finally:
            client.cancel(list(futures))
