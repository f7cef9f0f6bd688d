"""Nothing lost, nothing clobbered: the run folder's guarantees, tried the way users break them.

Each rule of the README's "Bad input never costs you data" paragraph has a test here: --force
replaces only run folders, concurrent runs cannot mix, SIGTERM and SIGKILL leave the file system
clean, tables are read strictly, and every failure is one keyed line with exit status 2.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.cli import main
from fleetsim.errors import FleetsimInputError
from fleetsim.io.folders import move_into_place, not_a_run_folder
from fleetsim.threads import ONE_THREAD

from .conftest import ROOT, SCENARIOS, scenario_text

ENV = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}


def cli(*args, cwd=None, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "fleetsim.cli", *map(str, args)], cwd=cwd,
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kw)


def tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` with its sha256."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def assert_complete(run: Path) -> None:
    """Every file matches the manifest's sha256 and nothing else is there."""
    manifest = json.loads((run / "manifest.json").read_text())
    files = tree(run)
    files.pop("manifest.json")
    assert files == manifest["files_sha256"]


def small(tmp_path, name="s", vehicles=3, extra="") -> Path:
    groups = textwrap.dedent(f"""
        [[groups]]
        name = "g"
        vehicles = {vehicles}
        headspace_gal = 10.5
        canister_g = {{ dist = "uniform", low = 40.0, high = 90.0 }}
        """)
    path = tmp_path / f"{name}.toml"
    path.write_text(scenario_text(groups, name=name, days=2, extra=extra))
    return path


def slow(tmp_path) -> Path:
    """A run of a few seconds: long enough to be interrupted."""
    return small(tmp_path, "slow", vehicles=1_500_000, extra="[output]\ntrace_vehicles = 0\n")


def one_error_line(err: str, key: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fleetsim: error: ") and key in lines[0], err
    assert "Traceback" not in err


def leftovers(parent: Path) -> list[str]:
    return [p.name for p in parent.iterdir() if ".partial-" in p.name or ".old-" in p.name]


# ------------------------------------------------------------------------------------------------
# 1. --force replaces only a fleetsim run folder


def test_force_refuses_a_user_folder_and_touches_nothing(tmp_path, capsys):
    proj = tmp_path / "proj"
    (proj / "data").mkdir(parents=True)
    (proj / "notes.txt").write_text("mine")
    (proj / "data" / "raw.csv").write_text("a,b\n1,2\n")
    scenario = small(proj)
    before = tree(proj)
    assert main(["run", str(scenario), "--out", str(proj), "--force"]) == 2
    one_error_line(capsys.readouterr().err, "--out")
    assert tree(proj) == before
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("keep")
    assert main(["run", str(scenario), "--out", str(other), "--force"]) == 2
    assert "not a fleetsim run folder" in capsys.readouterr().err
    assert tree(other) == {"keep.txt": hashlib.sha256(b"keep").hexdigest()}


def test_force_refuses_a_run_folder_holding_unlisted_files(tmp_path, capsys):
    scenario = small(tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    (out / "my-analysis.ipynb").write_text("{}")
    before = tree(out)
    assert main(["run", str(scenario), "--out", str(out), "--force"]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "--out")
    assert "my-analysis.ipynb" in err
    assert tree(out) == before


def test_out_dot_and_parents_of_the_scenario_are_refused(tmp_path, capsys, monkeypatch):
    scenario = small(tmp_path)
    monkeypatch.chdir(tmp_path)
    before = tree(tmp_path)
    for out in (".", str(tmp_path), str(tmp_path.parent)):
        assert main(["run", str(scenario), "--out", out, "--force"]) == 2
        one_error_line(capsys.readouterr().err, "--out")
    assert tree(tmp_path) == before


def test_force_replaces_a_run_folder_completely(tmp_path):
    scenario = small(tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    assert not_a_run_folder(out) is None
    assert main(["run", str(scenario), "--out", str(out), "--force"]) == 0
    assert_complete(out)
    assert (out / "figures").is_dir()
    assert leftovers(tmp_path) == []


# ------------------------------------------------------------------------------------------------
# 2. Concurrent runs


def test_two_runs_into_one_missing_folder_one_wins(tmp_path):
    scenario = small(tmp_path, vehicles=200_000)
    out = tmp_path / "race"
    procs = [cli("run", scenario, "--out", out, "--no-figures") for _ in range(2)]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(r[0] for r in results)
    assert codes == [0, 2], results
    loser = next(r for r in results if r[0] == 2)
    assert "--out" in loser[2] and ("exists" in loser[2] or "another run" in loser[2])
    assert_complete(out)
    assert leftovers(tmp_path) == []


def test_two_forced_runs_leave_one_complete_folder(tmp_path):
    scenario = small(tmp_path, vehicles=200_000)
    out = tmp_path / "race"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    procs = [cli("run", scenario, "--out", out, "--force", "--no-figures") for _ in range(2)]
    codes = [p.wait(timeout=300) for p in procs]
    assert 0 in codes and set(codes) <= {0, 2}
    assert_complete(out)
    assert leftovers(tmp_path) == []


def test_final_rename_never_replaces_a_folder_that_appeared(tmp_path):
    tmp, out = tmp_path / ".new.partial", tmp_path / "new"
    tmp.mkdir()
    (tmp / "a.txt").write_text("new")
    out.mkdir()
    (out / "b.txt").write_text("someone else's")
    with pytest.raises(FleetsimInputError, match="--out: .* exists"):
        move_into_place(tmp, out, force=False)
    assert tree(out) == {"b.txt": hashlib.sha256(b"someone else's").hexdigest()}
    with pytest.raises(FleetsimInputError, match="not a fleetsim run folder"):
        move_into_place(tmp, out, force=True)
    assert (out / "b.txt").read_text() == "someone else's"


# ------------------------------------------------------------------------------------------------
# 3. Signals


def _wait_for_partial(parent: Path, proc, timeout=120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if any(".partial-" in p.name for p in parent.iterdir()):
            time.sleep(0.5)  # well inside the run
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the run never started writing")


def _forced_run_in_progress(tmp_path):
    """An earlier run folder, and a slow --force run over it caught while it writes:
    (the folder, its files' hashes, the running process)."""
    out = tmp_path / "run"
    assert main(["run", str(small(tmp_path)), "--out", str(out), "--no-figures"]) == 0
    before = tree(out)
    proc = cli("run", slow(tmp_path), "--out", out, "--force", "--no-figures")
    _wait_for_partial(tmp_path, proc)
    return out, before, proc


def test_sigterm_removes_the_partial_folder_and_keeps_the_old_run(tmp_path):
    out, before, proc = _forced_run_in_progress(tmp_path)
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    code = proc.wait(timeout=30)
    _, err = proc.communicate()
    assert time.monotonic() - sent < 10
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "SIGTERM" in lines[0], (code, err)
    assert leftovers(tmp_path) == []
    assert tree(out) == before


def test_after_sigkill_the_next_run_into_that_target_removes_the_dead_partial(tmp_path):
    out, before, proc = _forced_run_in_progress(tmp_path)
    proc.kill()
    proc.wait(timeout=30)
    assert leftovers(tmp_path), "SIGKILL cannot be caught: the partial folder stays"
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".lock")] == []
    assert tree(out) == before
    # Another target in the same parent leaves it alone: only the run into it may remove it.
    assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / "next"),
                 "--no-figures"]) == 0
    assert leftovers(tmp_path)
    assert main(["run", str(small(tmp_path)), "--out", str(out), "--force",
                 "--no-figures"]) == 0
    assert leftovers(tmp_path) == []
    assert_complete(out)


# ------------------------------------------------------------------------------------------------
# 4. Tables are read strictly; their ids are kept


def _table_scenario(tmp_path, csv_text: str, name="t") -> Path:
    (tmp_path / "v.csv").write_text(csv_text)
    groups = '[[groups]]\nname = "m"\ntable = "v.csv"\n'
    path = tmp_path / f"{name}.toml"
    path.write_text(scenario_text(groups, name=name, days=2))
    return path


@pytest.mark.parametrize("csv_text, row", [
    ("vehicle_id,canister_g,headspace_gal\n1,100,10\n15,120,0.9,\n", 3),
    ("vehicle_id,canister_g,headspace_gal\n1,100\n2,100,10\n", 2),
    ("canister_g,headspace_gal,capacity_fraction\n100,10,0.9\n15,120,0.9,7\n", 3),
])
def test_ragged_csv_rows_are_errors_naming_file_and_row(tmp_path, capsys, csv_text, row):
    scenario = _table_scenario(tmp_path, csv_text)
    assert main(["run", str(scenario), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "groups[0].table")
    assert "v.csv" in err and f"row {row}" in err
    assert not (tmp_path / "o").exists()


def test_duplicate_vehicle_ids_are_an_error(tmp_path, capsys):
    scenario = _table_scenario(
        tmp_path, "vehicle_id,canister_g,headspace_gal\nA-1,100,10\nB-2,90,10\nA-1,80,10\n")
    assert main(["validate", str(scenario)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "vehicle_id")
    assert "'A-1'" in err and "rows 2 and 4" in err


def test_table_ids_join_back_to_the_users_data(tmp_path):
    scenario = _table_scenario(
        tmp_path, "vehicle_id,canister_g,headspace_gal\nE77-7558,100,10\nE77-7001,90,12\n")
    out = tmp_path / "o"
    assert main(["run", str(scenario), "--out", str(out), "--hourly-vehicles",
                 "--no-figures"]) == 0
    for table in ("vehicles", "vehicle_daily", "vehicle_hourly", "traces"):
        ids = pd.read_parquet(out / f"{table}.parquet")["vehicle_id"]
        assert list(dict.fromkeys(ids)) == ["E77-7558", "E77-7001"], table
    vehicles = pd.read_parquet(out / "vehicles.parquet").set_index("vehicle_id")
    assert vehicles.loc["E77-7001", "headspace_gal"] == 12.0


def test_numeric_table_ids_stay_numbers_and_sampled_groups_keep_numbering(tmp_path):
    (tmp_path / "v.csv").write_text("vehicle_id,canister_g,headspace_gal\n7558,100,10\n"
                                    "7001,90,12\n")
    groups = textwrap.dedent("""
        [[groups]]
        name = "sampled"
        vehicles = 3
        headspace_gal = 10.0
        canister_g = 80.0
        [[groups]]
        name = "m"
        table = "v.csv"
        """)
    path = tmp_path / "n.toml"
    path.write_text(scenario_text(groups, name="n", days=1))
    vehicles = fleetsim.run(fleetsim.load_scenario(path), tmp_path / "o", figures=False).vehicles
    assert vehicles["vehicle_id"].tolist() == [0, 1, 2, 7558, 7001]
    assert vehicles["vehicle_id"].dtype == np.int64


# ------------------------------------------------------------------------------------------------
# 5. Every failure is one keyed line with exit 2


@pytest.mark.parametrize("change, key", [
    (("canister_g = 80.0", "canister_g = 1e308"), "groups[0].canister_g"),
    (("vehicles = 1", "vehicles = 1000000000000"), "groups[0].vehicles"),
    (("vehicles = 1", "vehicles = 1\nweight = 0"), "groups[0].weight"),
    (("[canister]", "[analysis]\ncurve_max_tvg_g = 1e-9\n[canister]"),
     "analysis.curve_max_tvg_g"),
    (("vehicles = 1\nheadspace_gal = 10.5\ncanister_g = 80.0", "vehicles = 200\n"
      'headspace_gal = 10.5\ncanister_g = { dist = "normal", mean = 5.0, sd = 50.0 }'),
     "groups[0].canister_g"),
    (("canister_g = 80.0\n", "canister_g = 80.0\nweight = 1e308\n[[groups]]\nname = \"h\"\n"
      "vehicles = 1\nweight = 1e308\nheadspace_gal = 10.5\ncanister_g = 80.0\n"), "weight"),
    (("canister_g = 80.0", 'canister_g = { dist = "empirical", values = [60.0, 80.0], '
      "weights = [1e308, 1e308] }"), "groups[0].canister_g.weights"),
])
def test_absurd_values_are_one_keyed_line_in_validate_and_run(tmp_path, capsys, change, key):
    text = scenario_text(name="absurd")
    assert change[0] in text
    text = text.replace(*change)
    path = tmp_path / "a.toml"
    path.write_text(text)
    for args in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        assert main(args) == 2
        one_error_line(capsys.readouterr().err, key)
    assert not (tmp_path / "o").exists()
    assert leftovers(tmp_path) == []


def test_initial_load_above_every_capacity_warns(tmp_path, capsys):
    path = tmp_path / "w.toml"
    path.write_text(scenario_text(name="w", canister="backpurge_fraction = 0.35\n"
                                  "initial_load_g = 500.0"))
    assert main(["validate", str(path)]) == 0
    err = capsys.readouterr().err
    assert err.count("fleetsim: warning: canister.initial_load_g") == 1, err


@pytest.mark.parametrize("args, key", [
    (["--workers", "2"], "--workers"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    (["--engine", "dask", "--workers", "0"], "--workers"),
    (["--chunk-size", "0"], "--chunk-size"),
])
def test_options_that_would_do_nothing_are_errors(tmp_path, capsys, args, key):
    scenario = small(tmp_path)
    assert main(["run", str(scenario), "--out", str(tmp_path / "o"), *args]) == 2
    one_error_line(capsys.readouterr().err, key)
    assert not (tmp_path / "o").exists()


def test_out_below_a_file_and_an_unwritable_parent(tmp_path, capsys, monkeypatch):
    scenario = small(tmp_path)
    (tmp_path / "afile").write_text("x")
    assert main(["run", str(scenario), "--out", str(tmp_path / "afile" / "sub")]) == 2
    one_error_line(capsys.readouterr().err, "--out")

    def refuse(self, *a, **k):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)
    assert main(["run", str(scenario), "--out", str(tmp_path / "locked" / "run")]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "--out")
    assert "Permission denied" in err


def test_plot_on_a_truncated_parquet_file(tmp_path, capsys):
    scenario = small(tmp_path)
    out = tmp_path / "o"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    data = (out / "curves.parquet").read_bytes()
    (out / "curves.parquet").write_bytes(data[: len(data) // 2])
    assert main(["plot", str(out)]) == 2
    one_error_line(capsys.readouterr().err, "curves.parquet")


def test_figures_read_only_the_small_tables(tmp_path, capsys):
    """Bounded memory: the figures never open the per-vehicle files."""
    scenario = small(tmp_path)
    out = tmp_path / "o"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    (out / "vehicles.parquet").unlink()
    (out / "vehicle_daily.parquet").unlink()
    from fleetsim.plot import plot_run

    plot_run(out)  # the drawing itself: `fleetsim plot` refuses a folder missing its files
    assert (out / "figures" / "normalized_curves.png").stat().st_size > 10_000
    assert (out / "figures" / "load_traces.png").stat().st_size > 10_000


@pytest.mark.parametrize("record, message", [
    ("time_h,temp_f,breakthrough_g\n0,65,0\n1,75,2\n2,85,1\n", "row 4"),
    ("time_h,temp_f,breakthrough_g\n0,65,0\n1,abc,0\n", "row 3 column temp_f"),
    ("time_h,temp_f,breakthrough_g\n0,65,0\n1,70,0,9\n", "row 3"),
])
def test_reconstruct_rejects_bad_records_with_the_row(tmp_path, capsys, record, message):
    path = tmp_path / "rec.csv"
    path.write_text(record)
    assert main(["reconstruct", str(path), "--rvp-psi", "9", "--headspace-gal", "10",
                 "--canister-g", "100"]) == 2
    err = capsys.readouterr().err
    one_error_line(err, message)
    assert not (tmp_path / "rec-tvg-tvv").exists()


def test_validate_on_a_sweep_file_says_so(capsys):
    assert main(["validate", str(SCENARIOS / "sweeps" / "rvp-temperature.toml")]) == 0
    assert "sweep file" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------------
# 6. The Python API speaks the same language; 7. exports read back as numbers


@pytest.mark.parametrize("call, name", [
    (lambda: fleetsim.tank_vapor_generated("abc", 65.0, 105.0), "rvp_psi"),
    (lambda: fleetsim.tank_vapor_generated("9", 65.0, 105.0), "rvp_psi"),
    (lambda: fleetsim.tank_vapor_generated(9.0, 65.0, [100.0, "x"]), "t_end_f"),
    (lambda: fleetsim.Hyperbola("a", -1.2, 1.15, 3.12, 187, 20), "A"),
    (lambda: fleetsim.Hyperbola(-0.071, -1.2, -1.15, 3.12, 187, 20), "C"),
])
def test_api_errors_name_the_argument(call, name):
    with pytest.raises(FleetsimInputError, match=rf"^{name}: "):
        call()


def test_run_api_checks_options_and_has_a_short_repr(tmp_path):
    scenario = fleetsim.load_scenario(small(tmp_path))
    with pytest.raises(FleetsimInputError, match="chunk_size"):
        fleetsim.run(scenario, tmp_path / "o", chunk_size=0)
    assert not (tmp_path / "o").exists()
    result = fleetsim.run(scenario, tmp_path / "o", figures=False)
    again = fleetsim.run(scenario, tmp_path / "o", figures=False, force=True)
    assert len(repr(result)) < 200 and "RunResult" in repr(again)


def test_every_csv_column_reads_back_as_numbers(tmp_path):
    out = tmp_path / "o"
    assert main(["run", str(SCENARIOS / "e77-nonideal.toml"), "--out", str(out),
                 "--no-figures"]) == 0
    coeffs = pd.read_csv(out / "cumtvvcoeffs.csv")
    for col in coeffs.columns:
        if col not in ("group", "tvvEquation", "fit_points"):
            assert pd.api.types.is_float_dtype(coeffs[col]), col
    text = (out / "cumtvvcoeffs.csv").read_text()
    assert "np." not in text


def test_user_folders_with_leftover_like_names_are_never_touched(tmp_path):
    """Only what fleetsim can prove it made (its marker inside, the exact name for the target
    being written, a dead owner) is removed or restored; a user's dotted folders never are."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    users = [".data.old-20240101", ".thesis.partial-20240315", f".notes.old-{dead.pid}",
             f".run.partial-{dead.pid}", f".run.partial-{dead.pid}-0123abcd",
             f".run.old-{dead.pid}-0123abcd", f".x.partial-{dead.pid}-0123abcd"]
    for name in users:
        (tmp_path / name / "sub").mkdir(parents=True)
        (tmp_path / name / "sub" / "draft.tex").write_text(name)
    # A forged marker that names another target, and a file with a leftover name.
    (tmp_path / ".run.partial-1-00000000").mkdir()
    (tmp_path / ".run.partial-1-00000000" / ".fleetsim-partial.json").write_text(json.dumps(
        {"target": str(tmp_path / "other"), "pid": 1, "token": "00000000"}))
    (tmp_path / ".bashrc.old-20240101").write_text("alias ll='ls -l'\n")
    before = tree(tmp_path)
    for out in ("run", "notes", "data", "thesis", "x"):
        assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / out),
                     "--no-figures"]) == 0
    after = tree(tmp_path)
    assert {k: v for k, v in after.items() if k in before} == before
    assert not (tmp_path / "bashrc").exists()
    rec = tmp_path / "rec.csv"
    rec.write_text("time_h,temp_f,breakthrough_g\n0,70,0\n1,80,0\n2,90,1\n3,95,3\n")
    assert main(["reconstruct", str(rec), "--rvp-psi", "9", "--headspace-gal", "10",
                 "--canister-g", "100", "--out", str(tmp_path / ".bashrc")]) == 0
    assert (tmp_path / ".bashrc.old-20240101").read_text() == "alias ll='ls -l'\n"
    assert not (tmp_path / "bashrc").exists()


def test_a_dead_runs_marked_partial_is_removed_by_the_next_run_into_its_target(tmp_path):
    from fleetsim.io.folders import PartialFolder

    dead = PartialFolder(tmp_path / "run")  # as a run killed by SIGKILL leaves it
    (dead.path / "vehicles.parquet").write_bytes(b"x" * 100)
    dead.release()  # the kernel drops the lock of a dead process
    assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / "run"),
                 "--no-figures"]) == 0
    assert not dead.path.exists()
    assert leftovers(tmp_path) == []


def test_a_live_partial_refuses_a_second_run_into_its_target(tmp_path, capsys):
    from fleetsim.io.folders import PartialFolder

    live = PartialFolder(tmp_path / "run")
    try:
        assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / "run"),
                     "--no-figures"]) == 2
        one_error_line(capsys.readouterr().err, "another run")
        assert live.path.is_dir() and not (tmp_path / "run").exists()
    finally:
        live.remove()
    assert leftovers(tmp_path) == []


def test_of_two_live_partials_the_first_marked_goes_on_so_both_never_refuse(tmp_path):
    """Two runs started together each see the other's live partial: the one marked first goes
    on and the other refuses (under load both used to refuse). The younger partial is made by
    hand here, marked a second later, its lock held as its run would hold it."""
    from fleetsim.errors import FleetsimInputError
    from fleetsim.io.folders import MARKER, PartialFolder, _lock_folder

    out = tmp_path / "run"
    younger = tmp_path / f".run.partial-{os.getpid()}-feedbeef"
    younger.mkdir()
    fd = _lock_folder(younger)
    (younger / MARKER).write_text(json.dumps({
        "fleetsim": "partial run folder", "target": str(out), "pid": os.getpid(),
        "start_time": None, "token": "feedbeef", "created_ns": time.time_ns() + 10**9}))
    try:
        first = PartialFolder(out)  # marked before the younger one: it goes on
        try:
            with pytest.raises(FleetsimInputError, match="another run"):
                PartialFolder(out)  # marked after both: it refuses
        finally:
            first.remove()
        assert younger.is_dir()  # a live partial is never touched
    finally:
        os.close(fd)
        shutil.rmtree(younger)


def test_no_lock_file_is_made_and_a_users_lock_file_or_link_is_untouched(tmp_path):
    thesis = tmp_path / "thesis.txt"
    thesis.write_text("chapter 1")
    (tmp_path / ".run.lock").symlink_to(thesis)
    (tmp_path / ".other.lock").write_text("mine")
    before = tree(tmp_path)
    for out in ("run", "other"):
        assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / out),
                     "--no-figures"]) == 0
    assert thesis.read_text() == "chapter 1"
    assert (tmp_path / ".run.lock").is_symlink() and (tmp_path / ".other.lock").exists()
    assert {k: v for k, v in tree(tmp_path).items() if k in before} == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == [
        ".other.lock", ".run.lock"]


def test_the_command_keeps_its_status_and_output_and_skips_the_last_collections(tmp_path):
    """``fleetsim`` (cli.console) freezes the collector before the interpreter exits, and its
    exit status and printed lines are those of main()."""
    probe = textwrap.dedent("""
        import atexit, gc, sys
        from fleetsim import cli
        atexit.register(lambda: print("frozen", gc.get_freeze_count() > 0, file=sys.stderr))
        sys.argv = ["fleetsim", *sys.argv[1:]]
        cli.console()
    """)
    good = small(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("vehicles = 3", "vehicles = -3"))
    for scenario, status in ((good, 0), (bad, 2)):
        done = subprocess.run([sys.executable, "-c", probe, "validate", str(scenario)], env=ENV,
                              capture_output=True, text=True)
        assert done.returncode == status, done.stderr
        assert done.stderr.splitlines()[-1] == "frozen True"
        if status:
            assert done.stderr.splitlines()[0].startswith("fleetsim: error: groups[0].vehicles")
        else:
            assert ": ok" in done.stdout


@pytest.mark.parametrize("preset", [None, "3"])
def test_the_command_holds_blas_to_one_thread_unless_the_user_set_it(tmp_path, preset):
    """``fleetsim`` sets fleetsim.threads.ONE_THREAD before NumPy loads (importing the command
    line loads none), keeps a value the user set, and main() called from Python sets nothing."""
    probe = textwrap.dedent("""
        import os, sys
        from fleetsim import cli
        print("numpy before", "numpy" in sys.modules)
        def main(argv=None):
            print("numpy at main", "numpy" in sys.modules)
            print("blas", os.environ.get("OPENBLAS_NUM_THREADS"), os.environ.get("OMP_NUM_THREADS"))
            return 0
        if sys.argv[1] == "main":
            cli.main(["validate", "no-such-scenario.toml"])  # status 2, one line on stderr
            print("blas", os.environ.get("OPENBLAS_NUM_THREADS"))
        else:
            cli.main = main
            cli.console()
    """)
    env = {k: v for k, v in ENV.items() if k not in ONE_THREAD}
    if preset:
        env["OPENBLAS_NUM_THREADS"] = preset
    command = subprocess.run([sys.executable, "-c", probe, "console"], env=env,
                             capture_output=True, text=True)
    assert command.returncode == 0, command.stderr
    assert command.stdout.splitlines() == [
        "numpy before False", "numpy at main False", f"blas {preset or '1'} 1"]
    library = subprocess.run([sys.executable, "-c", probe, "main"], env=env,
                             capture_output=True, text=True)
    assert library.returncode == 0, library.stderr
    assert library.stdout.splitlines()[-1] == f"blas {preset}"


def test_the_command_freezes_what_its_imports_made_before_it_runs(tmp_path):
    """``fleetsim run`` (cli.console) imports without the collector, then moves what the
    imports made out of its reach and turns it back on before the run starts; main() called
    from Python leaves the collector alone."""
    probe = textwrap.dedent("""
        import gc, sys
        from fleetsim import cli, runner
        def run(*args, **kwargs):
            print("frozen at run", gc.get_freeze_count() > 0, "collector on", gc.isenabled())
            raise KeyboardInterrupt
        runner.run = run
        argv = ["run", sys.argv[2], "--out", sys.argv[3]]
        if sys.argv[1] == "main":
            sys.exit(cli.main(argv))
        else:
            sys.argv = ["fleetsim", *argv]
            cli.console()
    """)
    for how, frozen in (("console", True), ("main", False)):
        done = subprocess.run([sys.executable, "-c", probe, how, str(small(tmp_path)),
                               str(tmp_path / how)], env=ENV, capture_output=True, text=True)
        assert done.stdout.splitlines() == [f"frozen at run {frozen} collector on True"], \
            done.stderr
        assert done.returncode == 128 + signal.SIGINT


# ------------------------------------------------------------------------------------------------
# --force replaces a run folder only as fleetsim wrote it


def _run_folder(tmp_path, figures=False) -> tuple[Path, Path]:
    scenario = small(tmp_path)
    out = tmp_path / "run"
    args = ["run", str(scenario), "--out", str(out)] + ([] if figures else ["--no-figures"])
    assert main(args) == 0
    return scenario, out


@pytest.mark.parametrize("edit", ["append", "same-size", "truncate"])
def test_force_refuses_a_run_folder_whose_files_were_edited(tmp_path, capsys, edit):
    scenario, out = _run_folder(tmp_path)
    target = out / "cumtvvcoeffs.csv"
    text = target.read_bytes()
    target.write_bytes({"append": text + b"# my note\n",
                        # another last character, whatever the file's was
                        "same-size": text[:-2] + (b"8\n" if text[-2:] == b"9\n" else b"9\n"),
                        "truncate": text[:10]}[edit])
    before = tree(out)
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "--out")
    assert "cumtvvcoeffs.csv" in err
    assert tree(out) == before


def test_force_refuses_a_forged_manifest_listing_a_users_file(tmp_path, capsys):
    scenario, out = _run_folder(tmp_path)
    (out / "thesis.tex").write_text("\\chapter{Results}")
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["files_sha256"]["thesis.tex"] = "0" * 64
    (out / "manifest.json").write_text(json.dumps(manifest))
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "--out")
    assert "thesis.tex" in err
    assert (out / "thesis.tex").read_text() == "\\chapter{Results}"


def test_force_refuses_a_listed_file_replaced_by_a_link(tmp_path, capsys):
    scenario, out = _run_folder(tmp_path)
    mine = tmp_path / "mine.csv"
    (out / "cumtvvcoeffs.csv").rename(mine)
    (out / "cumtvvcoeffs.csv").symlink_to(mine)
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 2
    one_error_line(capsys.readouterr().err, "cumtvvcoeffs.csv")
    assert mine.is_file()


def test_plot_lists_what_it_draws_so_force_still_replaces_the_folder(tmp_path, capsys):
    scenario, out = _run_folder(tmp_path)  # no figures: plot adds them all
    assert main(["plot", str(out)]) == 0
    capsys.readouterr()
    assert list((out / "figures").glob("*.png"))
    assert_complete(out)
    assert not_a_run_folder(out) is None
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 0
    assert_complete(out)


# ------------------------------------------------------------------------------------------------
# Signals during cleanup


@pytest.mark.parametrize("second", [(signal.SIGINT, 0.01), (signal.SIGINT, 0.05),
                                    (signal.SIGTERM, 0.02), (signal.SIGINT, 0.1)])
def test_a_second_signal_during_cleanup_is_ignored_until_it_is_done(tmp_path, second):
    out, before, proc = _forced_run_in_progress(tmp_path)
    proc.send_signal(signal.SIGINT)
    time.sleep(second[1])
    with __import__("contextlib").suppress(ProcessLookupError):
        proc.send_signal(second[0])
        time.sleep(0.01)
        proc.send_signal(second[0])
    code = proc.wait(timeout=60)
    _, err = proc.communicate()
    assert code in (130, 143), (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "removed" in lines[0]
    assert leftovers(tmp_path) == []
    assert tree(out) == before


@pytest.mark.parametrize("call, name", [
    (lambda p: fleetsim.run({"scenario": {"name": "x"}}), "scenario"),
    (lambda p: fleetsim.run(42), "scenario"),
    (lambda p: fleetsim.run(fleetsim.load_scenario(small(p)), out_dir=123), "out_dir"),
    (lambda p: fleetsim.run(fleetsim.load_scenario(small(p)), p / "o", force="no"), "force"),
    (lambda p: fleetsim.run(fleetsim.load_scenario(small(p)), p / "o", figures=1), "figures"),
    (lambda p: fleetsim.run(fleetsim.load_scenario(small(p)), p / "o",
                            hourly_vehicles="yes"), "hourly_vehicles"),
])
def test_run_api_refuses_wrong_types_naming_the_argument(tmp_path, call, name):
    with pytest.raises(FleetsimInputError, match=rf"^{name}: "):
        call(tmp_path)
    assert not (tmp_path / "o").exists()


def test_table_weights_whose_sum_overflows_name_the_weight_column(tmp_path, capsys):
    path = _table_scenario(tmp_path, "weight,canister_g,headspace_gal\n1e308,80,10\n1e308,90,10\n")
    for args in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        assert main(args) == 2
        one_error_line(capsys.readouterr().err, "column weight")
    assert not (tmp_path / "o").exists()


def _make_odd_file(tmp_path, kind) -> str:
    """A table path of a kind that is not a readable regular file: (name in the scenario)."""
    name = f"{kind}.csv"
    target = tmp_path / name
    if kind == "loop":
        (tmp_path / "loop-b.csv").symlink_to(target)
        target.symlink_to(tmp_path / "loop-b.csv")
    elif kind == "folder":
        target.mkdir()
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "device":
        target.symlink_to("/dev/zero")
    elif kind == "dangling":
        target.symlink_to(tmp_path / "gone.csv")
    return name


@pytest.mark.parametrize("kind, why", [
    ("loop", "symlink loop"), ("folder", "is a folder"), ("fifo", "named pipe"),
    ("device", "is a device"), ("dangling", "link to a file that does not exist"),
    ("missing", "file not found"),
])
@pytest.mark.parametrize("where", ["table", "trips"])
def test_table_and_trip_files_that_are_not_files_get_their_reason(tmp_path, capsys, kind, why,
                                                                   where):
    name = _make_odd_file(tmp_path, kind)
    if where == "table":
        groups = f'[[groups]]\nname = "m"\ntable = "{name}"\n'
        path = tmp_path / "t.toml"
        path.write_text(scenario_text(groups, name="t", days=1))
    else:
        path = tmp_path / "t.toml"
        path.write_text(scenario_text(name="t", days=1, extra=f'[activity]\ntrips = "{name}"\n'))
    for args in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        assert main(args) == 2
        err = capsys.readouterr().err
        one_error_line(err, why)
        assert name in err
    assert not (tmp_path / "o").exists()


def test_a_record_that_is_a_folder_or_loop_is_named_so(tmp_path, capsys):
    for kind, why in (("folder", "is a folder"), ("loop", "symlink loop")):
        name = _make_odd_file(tmp_path, kind)
        assert main(["reconstruct", str(tmp_path / name), "--rvp-psi", "9", "--headspace-gal",
                     "10", "--canister-g", "100"]) == 2
        one_error_line(capsys.readouterr().err, why)


def test_a_duplicated_header_column_is_named_as_itself(tmp_path, capsys):
    path = _table_scenario(tmp_path, "canister_g,headspace_gal,headspace_gal\n80,10,10\n")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "'headspace_gal' appears 2 times")
    assert "headspace_gal.1" not in err


def test_empty_and_nan_cells_are_told_apart(tmp_path, capsys):
    path = _table_scenario(tmp_path, "canister_g,headspace_gal\n80,\n90,NaN\n")
    assert main(["validate", str(path)]) == 2
    one_error_line(capsys.readouterr().err, "row 2 column headspace_gal")
    path = _table_scenario(tmp_path, "canister_g,headspace_gal\n80,10\n90,NaN\n")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "row 3 column headspace_gal")
    assert "'NaN'" in err and "empty" not in err
    rec = tmp_path / "r.csv"
    rec.write_text("time_h,temp_f,breakthrough_g\n0,70,\n1,80,0\n")
    assert main(["reconstruct", str(rec), "--rvp-psi", "9", "--headspace-gal", "10",
                 "--canister-g", "100"]) == 2
    assert "an empty cell" in capsys.readouterr().err


def test_a_read_only_file_system_names_out(tmp_path, capsys, monkeypatch):
    import errno

    real = Path.mkdir

    def refuse(self, *a, **k):
        if ".partial-" in self.name:
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "mkdir", refuse)
    assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / "run"),
                 "--no-figures"]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "--out")
    assert "Read-only file system" in err and ".partial" not in err and ".lock" not in err
    assert leftovers(tmp_path) == [] and not (tmp_path / "run").exists()


def test_a_full_disk_names_out_and_the_file_being_written(tmp_path, capsys, monkeypatch):
    import errno

    import fleetsim.io.writer as writer

    def full(arrow, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(writer, "_write_whole", full)
    assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / "run"),
                 "--no-figures"]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "--out")
    assert "No space left on device" in err and ".parquet" in err and ".partial" not in err
    assert leftovers(tmp_path) == [] and not (tmp_path / "run").exists()


def test_a_newline_in_a_path_stays_on_one_line(tmp_path, capsys):
    odd = tmp_path / "two\nlines.toml"
    assert main(["validate", str(odd)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "scenario")
    assert "\\n" in err


def test_a_target_that_appears_while_the_partial_is_made_leaves_no_partial(tmp_path,
                                                                           monkeypatch):
    """Two runs into one missing folder: the other commits between this run's first look at
    the target and its second (once its partial folder is locked). It refuses, and takes its
    partial folder with it (it was left behind, marked: the race test saw it now and then)."""
    from fleetsim.errors import FleetsimInputError
    from fleetsim.io import writer as writer_module

    out, looks = tmp_path / "race", []
    real = writer_module.check_target

    def other_run_commits_meanwhile(target, force, protect=(), key="--out"):
        looks.append(target)
        if len(looks) == 2:  # the second look: the other run's folder is in place by now
            target.mkdir()
            (target / "manifest.json").write_text("{}")
        return real(target, force, protect, key)

    monkeypatch.setattr(writer_module, "check_target", other_run_commits_meanwhile)
    with pytest.raises(FleetsimInputError, match="exists"):
        writer_module.RunWriter(out, force=False, scenario_sha256="")
    assert len(looks) == 2 and leftovers(tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["race"]
