"""The run's concurrent parts (issue 12's speed): the figure process, the writer's I/O thread and
the page advice. Each must give exactly what the plain sequential path gives, and must leave
nothing behind when the run fails or is killed."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fleetsim
from fleetsim import plot
from fleetsim.analysis import curves as curves_module
from fleetsim.figures import FigureWorker
from fleetsim.io import writer as writer_module

from .test_safety import ENV, _wait_for_partial, cli, leftovers, slow, small


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_figures_from_the_child_are_the_bytes_drawn_in_process(tmp_path):
    run = fleetsim.run(small(tmp_path, vehicles=50), tmp_path / "run")
    drawn = {p.name: _sha(p) for p in (run.path / "figures").iterdir()}
    assert set(drawn) == {"tvg_tvv_curves.png", "normalized_curves.png",
                          "daily_tvv_by_method.png", "load_traces.png"}
    again = tmp_path / "again"
    shutil.copytree(run.path, again)
    shutil.rmtree(again / "figures")
    files = plot.plot_run(again)
    assert {p.name: _sha(p) for p in files} == drawn
    # ...and the manifest lists the figures the child drew, with their hashes
    assert {k: v for k, v in run.manifest["files_sha256"].items()
            if k.startswith("figures/")} == {f"figures/{k}": v for k, v in drawn.items()}


def test_plot_run_names_draw_only_those_and_a_non_run_gets_no_figures_folder(tmp_path):
    run = fleetsim.run(small(tmp_path, vehicles=5), tmp_path / "run", figures=False)
    assert [p.name for p in plot.plot_run(run.path, ["load_traces"])] == ["load_traces.png"]
    assert [p.name for p in (run.path / "figures").iterdir()] == ["load_traces.png"]
    stranger = tmp_path / "mine"
    stranger.mkdir()
    with pytest.raises(fleetsim.FleetsimInputError, match="RUN_DIR: .* has no curves.parquet"):
        plot.plot_run(stranger)
    assert list(stranger.iterdir()) == []


def test_the_worker_reports_its_error_and_exits(tmp_path):
    child = FigureWorker()
    child.draw(tmp_path / "missing")
    with pytest.raises(RuntimeError, match="drawing the figures failed: .*is not a folder"):
        child.wait()
    assert all(p.exitcode == 0 for p in child.workers.processes)


def _children(pid: int, needle: str) -> list[int]:
    """Live (not zombie) processes whose parent is ``pid`` and whose command line has needle."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z" and needle in cmdline:
            found.append(int(entry.name))
    return found


def _gone(pid: int, timeout: float = 20.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return True
        if state == "Z":
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_a_killed_run_leaves_no_figure_process(tmp_path, how):
    proc = cli("run", slow(tmp_path), "--out", tmp_path / "run")
    _wait_for_partial(tmp_path, proc)
    # The command's workers are forks of it (the figure worker from its start, the fits'
    # once the run starts): the same command line, this command their parent.
    children = _children(proc.pid, "fleetsim")
    assert len(children) >= 1, "the figure worker starts with the run"
    proc.send_signal(signal.SIGTERM if how == "SIGTERM" else signal.SIGKILL)
    proc.wait(timeout=30)
    proc.communicate()
    # SIGTERM: the parent kills them while unwinding; SIGKILL: they see their parent gone.
    for child in children:
        assert _gone(child), f"a worker outlived its run ({how})"
    if how == "SIGTERM":
        assert leftovers(tmp_path) == []


def _tagged(tag: str) -> list[int]:
    """Live processes whose environment holds FLEETSIM_TEST_TAG=tag (a figure process inherits
    its command's environment, and an orphan keeps it after its parent is gone)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if f"FLEETSIM_TEST_TAG={tag}".encode() in environ and state != "Z":
            found.append(int(entry.name))
    return found


@pytest.mark.parametrize("failure", ["bad scenario", "folder exists"])
def test_the_command_started_figure_process_dies_with_a_run_that_never_starts(tmp_path,
                                                                               failure):
    """The command starts its figure process before its imports (cli.cmd_run); a run that
    fails before taking it over (a bad scenario, a folder that exists) must not leave it."""
    tag = f"{tmp_path.name}-{failure.replace(' ', '-')}"
    scenario = small(tmp_path)
    out = tmp_path / "run"
    if failure == "bad scenario":
        scenario.write_text(scenario.read_text().replace("days = 2", "days = -2"))
    else:
        out.mkdir()
    proc = subprocess.run([sys.executable, "-m", "fleetsim.cli", "run", str(scenario), "--out",
                           str(out)], env={**ENV, "FLEETSIM_TEST_TAG": tag},
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert _tagged(tag) == []


def test_a_figure_process_handed_to_a_run_that_fails_early_is_stopped(tmp_path):
    """fleetsim.run(plotter=...) takes the process over, even when the run fails before it
    starts (here: its folder exists and force is off)."""
    (tmp_path / "run").mkdir()
    child = FigureWorker()
    with pytest.raises(fleetsim.FleetsimInputError, match="exists"):
        fleetsim.run(small(tmp_path), tmp_path / "run", plotter=child)
    assert not any(p.is_alive() for p in child.workers.processes)


def test_a_failed_write_on_the_io_thread_fails_the_run_and_leaves_nothing(tmp_path, monkeypatch):
    calls = []
    real = pq.ParquetWriter.write_table

    def failing(self, table, row_group_size=None):
        calls.append(table.num_rows)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(self, table, row_group_size)

    monkeypatch.setattr(pq.ParquetWriter, "write_table", failing)
    monkeypatch.setattr(writer_module, "ROW_GROUP_ROWS", 64)
    with pytest.raises(OSError, match="No space left"):
        fleetsim.run(small(tmp_path, vehicles=500), tmp_path / "run", figures=False)
    assert not (tmp_path / "run").exists()
    assert leftovers(tmp_path) == []


def test_rows_are_laid_out_on_the_io_thread_and_a_failure_there_fails_the_run(tmp_path,
                                                                              monkeypatch):
    """The per-vehicle rows are laid out on the I/O thread, not the thread that steps; an error
    raised there fails the run like a failed write, and leaves nothing."""
    from fleetsim import runner

    where, real = [], runner.daily_rows

    def recording(*args):
        where.append(threading.current_thread().name)
        if len(where) == 3:
            raise MemoryError("no room for the rows")
        return real(*args)

    monkeypatch.setattr(runner, "daily_rows", recording)
    with pytest.raises(MemoryError, match="no room"):
        fleetsim.run(small(tmp_path, vehicles=4 * 4096), tmp_path / "run", figures=False,
                     chunk_size=4096)  # four chunks; the third one's rows fail
    assert len(where) == 3 and all(name.startswith("fleetsim-io") for name in where)
    assert not (tmp_path / "run").exists()
    assert leftovers(tmp_path) == []


def test_streamed_files_do_not_depend_on_the_io_thread_or_its_queue(tmp_path, monkeypatch):
    """The queue bound changes when writes happen, never what is written."""
    path = small(tmp_path, vehicles=3000)
    first = fleetsim.run(path, tmp_path / "a", figures=False, chunk_size=700)
    monkeypatch.setattr(writer_module, "IN_FLIGHT", 3)
    second = fleetsim.run(path, tmp_path / "b", figures=False, chunk_size=1024)
    for name in ("vehicles.parquet", "vehicle_daily.parquet"):
        assert _sha(first.path / name) == _sha(second.path / name)
        assert first.manifest["files_sha256"][name] == _sha(first.path / name)


def test_the_command_turns_numpys_page_advice_off_through_its_documented_switch():
    from fleetsim import process

    environ = {}
    process.plain_pages_by_default(environ)
    assert environ == {"NUMPY_MADVISE_HUGEPAGE": "0"}
    environ = {"NUMPY_MADVISE_HUGEPAGE": "1"}  # the user's own choice stays
    process.plain_pages_by_default(environ)
    assert environ == {"NUMPY_MADVISE_HUGEPAGE": "1"}
    # NumPy reads it when it loads: a fresh interpreter with it set has the advice off.
    out = subprocess.run([sys.executable, "-c", "import numpy as np; "
                          "print(np._core.multiarray._get_madvise_hugepage())"],
                         env=dict(os.environ, NUMPY_MADVISE_HUGEPAGE="0"), capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "False"


def test_the_figures_names_are_every_figure_once():
    from fleetsim import figures

    assert sorted(figures.FIGURE_NAMES) == sorted(plot.FIGURES)
    assert len(figures.FIGURE_NAMES) == len(set(figures.FIGURE_NAMES))
    assert {n: t for n, (t, _) in plot.FIGURES.items()} == figures.FIGURE_TABLES
    # The traces alone are written before the analysis finishes: their figure is asked first.
    assert figures.figures_of(["traces"]) == ["load_traces"]


def test_figures_asked_for_in_two_requests_are_all_answered(tmp_path):
    """The run asks for the load traces before its analysis and for the rest after: the child
    answers both, and wait() returns every file, the bytes plot_run draws."""
    from fleetsim.figures import FIGURE_NAMES, figures_of

    run = fleetsim.run(small(tmp_path, vehicles=30), tmp_path / "run", figures=False)
    child = FigureWorker()
    early = figures_of(["traces"])
    child.draw(run.path, early)
    child.draw(run.path, [n for n in FIGURE_NAMES if n not in early])
    files = child.wait()
    assert sorted(p.name for p in files) == sorted(
        ["load_traces.png", "tvg_tvv_curves.png", "normalized_curves.png",
         "daily_tvv_by_method.png"])
    drawn = {p.name: _sha(p) for p in files}
    shutil.rmtree(run.path / "figures")
    assert {p.name: _sha(p) for p in plot.plot_run(run.path)} == drawn


def test_chunks_built_ahead_on_a_thread_are_the_chunks_built_in_turn(tmp_path):
    from fleetsim import activity
    from fleetsim.runner import preflight, prepared_chunks

    scenario = fleetsim.load_scenario(small(tmp_path, vehicles=2500, extra=(
        '[activity]\nsource = "moves-sample"\n')))
    plan, timeline = preflight(scenario)
    got = list(prepared_chunks(scenario, plan, timeline, 600))
    assert [(gi, c.start, len(c)) for gi, c, _ in got] == [
        (gi, start, stop - start) for gi, start, stop in plan.chunks(600)]
    for gi, chunk, events in got:
        again = plan.build(gi, chunk.start, chunk.start + len(chunk))
        assert np.array_equal(again.canister_g, chunk.canister_g)
        assert np.array_equal(again.capacity_fraction, chunk.capacity_fraction)
        mine = activity.chunk_events(scenario, plan.trip_table, again, timeline)
        assert np.array_equal(mine.parked, events.parked)
        assert np.array_equal(mine.purge_retained, events.purge_retained)


def test_figures_a_dead_worker_left_are_drawn_here(tmp_path):
    """The worker killed before it draws: the run loses time, never a figure (the bytes
    plot_run draws)."""
    run = fleetsim.run(small(tmp_path, vehicles=30), tmp_path / "run", figures=False)
    child = FigureWorker()
    for process in child.workers.processes:
        process.kill()
        process.join()
    child.draw(run.path)
    drawn = {p.name: _sha(p) for p in child.wait()}
    assert "tvg_tvv_curves.png" in drawn
    shutil.rmtree(run.path / "figures")
    assert {p.name: _sha(p) for p in plot.plot_run(run.path)} == drawn


def test_two_figure_workers_draw_each_figure_once_the_bytes_drawn_here(tmp_path):
    """A widened FigureWorker (a run of many groups) hands the figures to its two workers in
    turn; together they draw every figure once, byte for byte what plot_run draws here."""
    run = fleetsim.run(small(tmp_path, vehicles=30), tmp_path / "run", figures=False)
    child = FigureWorker()
    child.widen()
    assert len(child.pools) == 2 and all(len(p.processes) == 1 for p in child.pools)
    names = list(plot.FIGURES)
    child.draw(run.path, names)
    assert [p for p, _, _ in child.asked] == [child.pools[i % 2] for i in range(len(names))]
    drawn = {p.name: _sha(p) for p in child.wait()}
    assert all(not p.is_alive() for pool in child.pools for p in pool.processes)
    shutil.rmtree(run.path / "figures")
    assert {p.name: _sha(p) for p in plot.plot_run(run.path)} == drawn


def test_a_whole_table_written_is_on_disk_when_write_returns(tmp_path, monkeypatch):
    """The figure process reads the small tables as soon as the analysis has written them, so
    ``write`` may not return while the I/O thread is still closing the file."""
    real_close = pq.ParquetWriter.close

    def slow_close(self):
        time.sleep(0.3)
        real_close(self)

    monkeypatch.setattr(pq.ParquetWriter, "close", slow_close)
    out = writer_module.RunWriter(tmp_path / "run", force=False, scenario_sha256="")
    try:
        out.write("fits", {c: [] for c in writer_module.sch.columns("fits")})
        assert pq.read_table(out.path("fits.parquet")).num_rows == 0
    finally:
        out.abort()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(0, 40), max_size=12), st.integers(1, 17))
def test_rebatch_cuts_every_batch_to_the_size_and_keeps_the_order(sizes, rows):
    values = np.arange(sum(sizes), dtype=float)
    edges = np.cumsum([0, *sizes])
    parts = [{"a": values[lo:hi], "b": -values[lo:hi]} for lo, hi in zip(edges[:-1], edges[1:])]
    batches = list(curves_module.rebatch(parts, rows))
    lengths = [len(b["a"]) for b in batches]
    assert all(n == rows for n in lengths[:-1]) and (not lengths or 0 < lengths[-1] <= rows)
    joined = np.concatenate([b["a"] for b in batches]) if batches else np.array([])
    assert joined.tobytes() == values.tobytes()
    assert all((b["b"] == -b["a"]).all() for b in batches)


def test_curves_from_the_kept_columns_are_the_curves_read_from_the_file(tmp_path, monkeypatch):
    """A run keeps the curve columns in memory up to KEEP_VEHICLES and reads vehicles.parquet
    back beyond; the analysis tables (and the MOVES export, which pools curves) are the same
    bytes either way, for a parked fleet of two groups and for a MOVES fleet."""
    from .test_moves_fleet import fleet_text

    two = small(tmp_path, vehicles=3000, extra=textwrap.dedent("""
        [[groups]]
        name = "h"
        vehicles = 1000
        headspace_gal = 8.0
        canister_g = { dist = "uniform", low = 60.0, high = 120.0 }
        """))
    moves = tmp_path / "mf.toml"
    moves.write_text(fleet_text(n=1500))
    tables = ("curves.parquet", "fits.parquet", "comparison.parquet", "cumtvvcoeffs.csv")
    for path, extra in ((two, ()), (moves, ("cumtvvcoeffs_moves.csv",))):
        kept = fleetsim.run(path, tmp_path / f"kept-{path.stem}", figures=False, chunk_size=700)
        with monkeypatch.context() as m:
            m.setattr(curves_module, "KEEP_VEHICLES", 0)
            read = fleetsim.run(path, tmp_path / f"read-{path.stem}", figures=False,
                                chunk_size=1024)
        for name in (*tables, *extra):
            assert _sha(kept.path / name) == _sha(read.path / name), (path.stem, name)


def _while_stepping(monkeypatch) -> list:
    """A list that holds an item while the run steps its fleet (runner._simulate runs)."""
    from fleetsim import runner

    stepping, real_simulate = [], runner._simulate

    def simulate(*args, **kwargs):
        stepping.append(True)
        try:
            return real_simulate(*args, **kwargs)
        finally:
            stepping.clear()

    monkeypatch.setattr(runner, "_simulate", simulate)
    return stepping


def test_each_group_is_analysed_as_soon_as_it_is_stepped(tmp_path, monkeypatch):
    """Every group but the last starts its analysis while the run still steps the fleet, in
    order, after its last chunk and before the next group's first (the last starts after);
    the same bytes as analysing them all afterwards: test_kept_curves_are_the_files_curves."""
    from fleetsim import runner
    from fleetsim.analysis.report import Analysis

    from .test_moves_fleet import fleet_text

    path = tmp_path / "mf.toml"
    path.write_text(fleet_text(n=1500))
    events, stepping = [], _while_stepping(monkeypatch)
    real_start, real_step = Analysis.start, runner.step_chunk

    def start(self, gi, tot, curve_columns=None):
        if gi not in self.halves:  # finish() asks again for every group: started once
            events.append(("start", gi, bool(stepping)))
        return real_start(self, gi, tot, curve_columns)

    def step(scenario, chunk, *args, **kwargs):
        events.append(("step", chunk.group_index, True))
        return real_step(scenario, chunk, *args, **kwargs)

    monkeypatch.setattr(Analysis, "start", start)
    monkeypatch.setattr(runner, "step_chunk", step)
    result = fleetsim.run(path, tmp_path / "run", figures=False, chunk_size=300)
    n = len(result.scenario.groups)
    started = [(gi, during) for kind, gi, during in events if kind == "start"]
    assert n > 2 and [gi for gi, _ in started] == list(range(n))
    assert all(during for _, during in started[:-1]) and not started[-1][1]
    for gi in range(n - 1):  # after its own last chunk, before the next group's first
        at = events.index(("start", gi, True))
        assert events[at - 1] == ("step", gi, True) and events[at + 1] == ("step", gi + 1, True)


@pytest.mark.parametrize("bootstrap", [0, 3])
def test_a_groups_second_half_is_done_while_the_fleet_steps(tmp_path, monkeypatch, bootstrap):
    """Without a bootstrap, a group whose fits are back has its second half (its fits' rows,
    the aggregate on its fit) done while the next groups step; with one (its resamples read
    the run's files) every second half waits for the fleet. Either way the tables are the
    bytes of doing every second half afterwards."""
    from fleetsim.analysis import report as report_module

    from .test_moves_fleet import fleet_text

    path = tmp_path / "mf.toml"
    path.write_text(fleet_text(n=1200, extra=f"[analysis]\nbootstrap = {bootstrap}\n"))
    monkeypatch.setattr(report_module, "POOL_MIN_FITS", 10**9)  # fits here: answered at once
    halves, stepping = [], _while_stepping(monkeypatch)
    real_finish = report_module.finish_group

    def finish(ctx, prep, fits):
        halves.append(bool(stepping))
        return real_finish(ctx, prep, fits)

    monkeypatch.setattr(report_module, "finish_group", finish)
    early = fleetsim.run(path, tmp_path / "early", figures=False, chunk_size=300)
    n = len(early.scenario.groups)
    assert n > 2 and len(halves) == n
    assert halves == ([True] * (n - 1) + [False] if not bootstrap else [False] * n)
    monkeypatch.setattr(report_module.Analysis, "_finish_answered", lambda self: None)
    late = fleetsim.run(path, tmp_path / "late", figures=False, chunk_size=300)
    for name in ("fleet_hourly", "comparison", "curves", "fits", "average_vehicles"):
        assert _sha(early.path / f"{name}.parquet") == _sha(late.path / f"{name}.parquet"), name


def test_each_figure_is_asked_for_once_its_tables_are_written(tmp_path, monkeypatch):
    """The run asks for the load traces once traces.parquet is written, for the curves'
    figures once the groups' tables are (before the fleet's rows exist), then for the rest:
    every figure once, each when every table it reads is on disk."""
    from fleetsim.figures import FIGURE_TABLES

    from .test_moves_fleet import fleet_text

    path = tmp_path / "mf.toml"
    path.write_text(fleet_text(n=600))
    asked = []
    real_draw = FigureWorker.draw

    def draw(self, run_dir, names=None, output=None):
        on_disk = {p.stem for p in Path(run_dir).glob("*.parquet")}
        asked.append((list(names), on_disk))
        return real_draw(self, run_dir, names, output)

    monkeypatch.setattr(FigureWorker, "draw", draw)
    fleetsim.run(path, tmp_path / "run")
    assert [names for names, _ in asked] == [
        ["load_traces"], ["tvg_tvv_curves", "normalized_curves"],
        ["model_years", "daily_tvv_by_method"]]
    for names, on_disk in asked:
        assert all(set(FIGURE_TABLES[n]) <= on_disk for n in names)
    assert "comparison" not in asked[1][1]  # the curves' figures did not wait for the fleet's


def test_the_command_gives_pyarrow_malloc_through_its_documented_switch():
    from fleetsim import process

    environ = {}
    process.arrow_on_malloc(environ)
    assert environ == {"ARROW_DEFAULT_MEMORY_POOL": "system"}
    environ = {"ARROW_DEFAULT_MEMORY_POOL": "jemalloc"}  # the user's own choice stays
    process.arrow_on_malloc(environ)
    assert environ == {"ARROW_DEFAULT_MEMORY_POOL": "jemalloc"}
    # PyArrow reads it when it loads: the command's process allocates from the system pool.
    out = subprocess.run([sys.executable, "-c", "import sys; from fleetsim import process; "
                          "process.arrow_on_malloc(); import pyarrow as pa; "
                          "print(pa.default_memory_pool().backend_name)"],
                         capture_output=True, text=True, check=True,
                         env={k: v for k, v in os.environ.items()
                              if k != "ARROW_DEFAULT_MEMORY_POOL"}).stdout.strip()
    assert out == "system"
