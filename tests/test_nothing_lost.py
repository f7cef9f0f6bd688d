"""Nothing lost, round four: `fleetsim plot` through the same folder layer as `run`, `--force`
only over a tree exactly as fleetsim wrote it, and every instant of the commit recoverable.

Signals at the commit's instants are delivered deterministically by the commit's own
checkpoints (:func:`fleetsim.io.folders.checkpoint`, driven by ``FLEETSIM_TEST_SIGNAL_AT``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from fleetsim.cli import main
from fleetsim.io.folders import MARKER, not_a_run_folder, sealed_manifest

from .test_safety import (
    ENV,
    _wait_for_partial,
    assert_complete,
    cli,
    leftovers,
    one_error_line,
    slow,
    small,
    tree,
)


def _run(tmp_path, name="run", figures=True, scenario=None):
    scenario = scenario or small(tmp_path)
    out = tmp_path / name
    args = ["run", str(scenario), "--out", str(out)] + ([] if figures else ["--no-figures"])
    assert main(args) == 0
    return scenario, out


def _cli_at(point: str, sig: str, *args, cwd=None):
    """The command, with signal ``sig`` delivered at the commit's checkpoint ``point``."""
    env = {**ENV, "FLEETSIM_TEST_SIGNAL_AT": point, "FLEETSIM_TEST_SIGNAL": sig}
    return subprocess.run([sys.executable, "-m", "fleetsim.cli", *map(str, args)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=300)


# ------------------------------------------------------------------------------------------------
# plot writes only into a run folder as fleetsim wrote it, never through a link


def test_plot_refuses_a_figure_replaced_by_a_link_and_leaves_the_users_file(tmp_path, capsys):
    _, out = _run(tmp_path)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "fig.png").write_bytes(b"my figure")
    (out / "figures" / "tvg_tvv_curves.png").unlink()
    (out / "figures" / "tvg_tvv_curves.png").symlink_to(mine / "fig.png")
    capsys.readouterr()
    assert main(["plot", str(out)]) == 2
    one_error_line(capsys.readouterr().err, "RUN_DIR")
    assert (mine / "fig.png").read_bytes() == b"my figure"


def test_plot_refuses_a_figures_folder_that_is_a_link(tmp_path, capsys):
    _, out = _run(tmp_path, figures=False)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "load_traces.png").write_bytes(b"mine")
    (out / "figures").symlink_to(mine)
    capsys.readouterr()
    assert main(["plot", str(out)]) == 2
    one_error_line(capsys.readouterr().err, "RUN_DIR")
    assert [p.name for p in mine.iterdir()] == ["load_traces.png"]
    assert (mine / "load_traces.png").read_bytes() == b"mine"


def test_plot_never_vouches_for_a_users_figure(tmp_path, capsys):
    """A user's own figures/model_years.png in a run that draws none: plot refuses the folder,
    so the manifest never lists the user's file and --force keeps refusing it."""
    scenario, out = _run(tmp_path)
    (out / "figures" / "model_years.png").write_bytes(b"my own figure")
    manifest = (out / "manifest.json").read_bytes()
    capsys.readouterr()
    assert main(["plot", str(out)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "RUN_DIR")
    assert "model_years.png" in err
    assert (out / "manifest.json").read_bytes() == manifest
    assert main(["run", str(scenario), "--out", str(out), "--force"]) == 2
    assert (out / "figures" / "model_years.png").read_bytes() == b"my own figure"


def test_plot_refuses_a_folder_without_a_manifest(tmp_path, capsys):
    _, out = _run(tmp_path)
    copy = tmp_path / "my-copy"
    copy.mkdir()
    for name in ("curves.parquet", "fits.parquet", "fleet_hourly.parquet", "comparison.parquet",
                 "traces.parquet", "average_vehicles.parquet"):
        (copy / name).write_bytes((out / name).read_bytes())
    (copy / "figures").mkdir()
    (copy / "figures" / "daily_tvv_by_method.png").write_bytes(b"mine")
    before = tree(copy)
    capsys.readouterr()
    assert main(["plot", str(copy)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "RUN_DIR")
    assert str(copy) in err
    assert tree(copy) == before
    assert leftovers(tmp_path) == []


def test_plot_redraws_and_the_manifest_lists_exactly_what_it_wrote(tmp_path, capsys):
    scenario, out = _run(tmp_path, figures=False)
    assert main(["plot", str(out)]) == 0
    drawn = sorted(p.name for p in (out / "figures").iterdir())
    assert drawn == ["daily_tvv_by_method.png", "load_traces.png", "normalized_curves.png",
                     "tvg_tvv_curves.png"]
    assert_complete(out)
    assert not_a_run_folder(out) is None and leftovers(tmp_path) == []
    assert main(["plot", str(out)]) == 0  # again: the folder it wrote verifies
    assert main(["run", str(scenario), "--out", str(out), "--force"]) == 0


def test_a_plot_killed_before_its_rename_leaves_the_folder_as_it_was(tmp_path):
    scenario, out = _run(tmp_path)
    before = tree(out)
    done = _cli_at("before-rename", "KILL", "plot", out)
    assert done.returncode == -signal.SIGKILL
    assert tree(out) == before
    assert not_a_run_folder(out) is None
    assert len(leftovers(tmp_path)) == 1  # its marked partial, removed by the next command
    assert main(["plot", str(out)]) == 0
    assert leftovers(tmp_path) == []
    assert main(["run", str(scenario), "--out", str(out), "--force"]) == 0


@pytest.mark.parametrize("point", ["after-rename", "after-old-removed"])
def test_a_plot_killed_after_its_rename_is_finished_by_the_next_command(tmp_path, point):
    scenario, out = _run(tmp_path)
    done = _cli_at(point, "KILL", "plot", out)
    assert done.returncode == -signal.SIGKILL
    assert (out / MARKER).exists()
    assert main(["run", str(scenario), "--out", str(out), "--force"]) == 0
    assert_complete(out)
    assert leftovers(tmp_path) == []


def test_a_full_disk_during_plot_names_the_file_and_keeps_the_folder(tmp_path, capsys,
                                                                     monkeypatch):
    import errno

    from fleetsim import plot

    _, out = _run(tmp_path)
    before = tree(out)

    def full(fig, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(plot, "_write", full)
    capsys.readouterr()
    assert main(["plot", str(out)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "RUN_DIR")
    assert "No space left on device" in err and str(out) in err and ".png" in err
    assert tree(out) == before and leftovers(tmp_path) == []


def test_plot_is_refused_while_a_run_writes_its_folder(tmp_path, capsys):
    """The run being replaced is not plottable: plot takes the lock a run takes."""
    _, out = _run(tmp_path, figures=False)
    proc = cli("run", slow(tmp_path), "--out", out, "--force", "--no-figures")
    try:
        _wait_for_partial(tmp_path, proc)
        capsys.readouterr()
        assert main(["plot", str(out)]) == 2
        one_error_line(capsys.readouterr().err, "being written by another run")
    finally:
        proc.kill()
        proc.wait()


def test_plot_refuses_a_folder_that_changed_while_it_drew(tmp_path, capsys, monkeypatch):
    from fleetsim import plot

    scenario, out = _run(tmp_path, figures=False)
    real = plot.plot_run

    def and_meanwhile(folder, names=None):
        drawn = real(folder, names)
        # A new manifest, as fleetsim writes it, for the same files: another version.
        data = json.loads((out / "manifest.json").read_text())
        data["seed"] = 12345
        (out / "manifest.json").write_text(sealed_manifest(data))
        return drawn

    monkeypatch.setattr(plot, "plot_run", and_meanwhile)
    capsys.readouterr()
    assert main(["plot", str(out)]) == 2
    one_error_line(capsys.readouterr().err, "changed")
    assert not (out / "figures").exists() and leftovers(tmp_path) == []


# ------------------------------------------------------------------------------------------------
# --force replaces a folder only when its whole tree is what fleetsim wrote


def test_force_refuses_an_empty_folder_the_user_made_inside(tmp_path, capsys):
    scenario, out = _run(tmp_path, figures=False)
    (out / "my-notes" / "sub").mkdir(parents=True)
    capsys.readouterr()
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "--out")
    assert "my-notes" in err
    assert (out / "my-notes" / "sub").is_dir()


@pytest.mark.parametrize("edit", ["key", "whitespace", "unsealed"])
def test_force_refuses_a_manifest_the_user_edited(tmp_path, capsys, edit):
    scenario, out = _run(tmp_path, figures=False)
    path = out / "manifest.json"
    data = json.loads(path.read_text())
    if edit == "key":
        data["my_note"] = "keep this"
        path.write_text(json.dumps(data, indent=2) + "\n")
    elif edit == "whitespace":
        path.write_text(path.read_text() + "\n")
    else:
        data.pop("manifest_sha256")
        path.write_text(json.dumps(data, indent=2) + "\n")
    before = path.read_bytes()
    capsys.readouterr()
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "--out")
    assert "manifest.json" in err
    assert path.read_bytes() == before


def test_force_refuses_a_hand_written_manifest_with_true_hashes(tmp_path, capsys):
    import hashlib

    folder = tmp_path / "thesis"
    folder.mkdir()
    (folder / "thesis.tex").write_text("\\chapter{Results}")
    body = (folder / "thesis.tex").read_bytes()
    (folder / "manifest.json").write_text(json.dumps({
        "fleetsim_version": "0.1.0", "files_sha256": {
            "thesis.tex": hashlib.sha256(body).hexdigest()},
        "files_bytes": {"thesis.tex": len(body)}}))
    capsys.readouterr()
    assert main(["run", str(small(tmp_path)), "--out", str(folder), "--force"]) == 2
    one_error_line(capsys.readouterr().err, "--out")
    assert (folder / "thesis.tex").read_bytes() == body


def test_force_refuses_a_folder_missing_a_file_it_lists(tmp_path, capsys):
    scenario, out = _run(tmp_path, figures=False)
    (out / "traces.parquet").unlink()
    capsys.readouterr()
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 2
    assert "traces.parquet" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------
# Every instant of the commit: SIGKILL leaves what the next run can prove is its own


@pytest.mark.parametrize("force", [False, True])
def test_sigkill_just_before_the_rename_is_cleaned_by_the_next_run(tmp_path, force):
    scenario = small(tmp_path)
    out = tmp_path / "run"
    if force:
        _run(tmp_path, scenario=scenario, figures=False)
    before = tree(out) if force else None
    args = ["run", scenario, "--out", out, "--no-figures"] + (["--force"] if force else [])
    assert _cli_at("before-rename", "KILL", *args).returncode == -signal.SIGKILL
    assert (tree(out) if force else None) == before
    assert len(leftovers(tmp_path)) == 1
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 0
    assert leftovers(tmp_path) == [] and not (out / MARKER).exists()
    assert_complete(out)


@pytest.mark.parametrize("point, force", [("after-rename", False), ("after-rename", True),
                                          ("after-old-removed", True)])
def test_sigkill_after_the_rename_is_finished_by_the_next_run(tmp_path, point, force):
    scenario = small(tmp_path)
    out = tmp_path / "run"
    if force:
        _run(tmp_path, scenario=scenario, figures=False)
    args = ["run", scenario, "--out", out, "--no-figures"] + (["--force"] if force else [])
    assert _cli_at(point, "KILL", *args).returncode == -signal.SIGKILL
    assert (out / MARKER).exists()
    # The killed run's folder is complete: the next run finishes its commit, then replaces it.
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 0
    assert leftovers(tmp_path) == [] and not (out / MARKER).exists()
    assert_complete(out)


def test_a_run_without_force_after_a_killed_commit_says_the_folder_exists(tmp_path, capsys):
    scenario = small(tmp_path)
    out = tmp_path / "run"
    args = ["run", scenario, "--out", out, "--no-figures"]
    assert _cli_at("after-rename", "KILL", *args).returncode == -signal.SIGKILL
    capsys.readouterr()
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 2
    one_error_line(capsys.readouterr().err, "pass --force")
    assert not (out / MARKER).exists() and not_a_run_folder(out) is None


# ------------------------------------------------------------------------------------------------
# The exit status and the last line say what is on disk


@pytest.mark.parametrize("sig, code", [("TERM", 143), ("INT", 130)])
def test_a_signal_as_the_partial_folder_is_made_leaves_nothing(tmp_path, sig, code):
    scenario = small(tmp_path)
    done = _cli_at("partial-made", sig, "run", scenario, "--out", tmp_path / "run",
                   "--no-figures")
    assert done.returncode == code, done.stderr
    assert leftovers(tmp_path) == [] and not (tmp_path / "run").exists()
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr
    assert "removed" in lines[0] or "nothing was written" in lines[0]


@pytest.mark.parametrize("point", ["after-rename", "before-rename"])
def test_ctrl_c_during_the_rename_says_the_run_is_in_place(tmp_path, point):
    """A signal while the folder is moved into place is held until it is: the new run is in
    place, the old one gone, and the line says so (not that the output was removed)."""
    scenario, out = _run(tmp_path, figures=False)
    old = tree(out)
    done = _cli_at(point, "INT", "run", scenario, "--out", out, "--force", "--no-figures",
                   "--hourly-vehicles")
    assert done.returncode == 130, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "in place" in lines[0] and "removed" not in lines[0], lines
    assert_complete(out)
    assert tree(out) != old and "vehicle_hourly.parquet" in tree(out)
    assert leftovers(tmp_path) == []


def test_an_interrupted_plot_does_not_talk_of_partial_output(tmp_path):
    _, out = _run(tmp_path)
    before = tree(out)
    done = _cli_at("partial-made", "INT", "plot", out)
    assert done.returncode == 130
    assert "partial output" not in done.stderr and "as it was" in done.stderr
    assert tree(out) == before and leftovers(tmp_path) == []


# ------------------------------------------------------------------------------------------------
# Nothing made that is not removed; what cannot be removed is named


def test_out_through_a_missing_folder_leaves_no_empty_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scenario = small(tmp_path)
    assert main(["run", str(scenario), "--out", "y/../z", "--no-figures"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "z"]
    assert_complete(tmp_path / "z")


def test_a_replaced_folder_that_cannot_be_removed_is_named_in_a_warning(tmp_path, capsys,
                                                                      monkeypatch):
    from fleetsim.io import folders

    scenario, out = _run(tmp_path, figures=False)
    monkeypatch.setattr(folders.shutil, "rmtree", lambda path, ignore_errors=False: None)
    capsys.readouterr()
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 0
    err = capsys.readouterr().err
    left = leftovers(tmp_path)
    assert len(left) == 1 and "warning" in err and left[0] in err


def test_a_long_out_name_fits_its_partial_folder(tmp_path, capsys):
    scenario = small(tmp_path)
    out = tmp_path / ("r" * 240)
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    assert_complete(out)
    assert main(["run", str(scenario), "--out", str(out), "--force", "--no-figures"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["s.toml", out.name])


# ------------------------------------------------------------------------------------------------
# A path is taken as written


def test_out_tilde_is_a_folder_named_tilde_and_its_summary_is_its_own(tmp_path, capsys,
                                                                    monkeypatch):
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    scenario = small(tmp_path)
    assert main(["run", str(scenario), "--out", "~", "--no-figures"]) == 0
    assert "Daily TVV" in capsys.readouterr().out
    assert_complete(work / "~")
    assert list(home.iterdir()) == []
    assert main(["show", "~"]) == 0
    assert main(["plot", "~"]) == 0
    assert_complete(work / "~")
    assert [p for p in home.rglob("*") if p.suffix in (".parquet", ".png")
            or p.name == "manifest.json"] == []


def test_out_empty_is_refused(tmp_path, capsys):
    assert main(["run", str(small(tmp_path)), "--out", ""]) == 2
    one_error_line(capsys.readouterr().err, "--out")


def test_plot_of_the_working_folder_is_refused(tmp_path, capsys, monkeypatch):
    _, out = _run(tmp_path)
    monkeypatch.chdir(out)
    before = tree(out)
    capsys.readouterr()
    assert main(["plot", "."]) == 2
    one_error_line(capsys.readouterr().err, "RUN_DIR")
    assert tree(out) == before
    assert os.getcwd() == str(out)


# ------------------------------------------------------------------------------------------------
# Bad input: one keyed line, exit 2, in validate and run alike


def _scenario(tmp_path, groups="", name="b", **kw):
    from .conftest import scenario_text

    path = tmp_path / f"{name}.toml"
    path.write_text(scenario_text(groups, name=name, days=2, **kw))
    return path


def _both(tmp_path, scenario, capsys, key):
    """validate and run refuse ``scenario`` with one line naming ``key``; no output."""
    for args in (["validate", str(scenario)],
                 ["run", str(scenario), "--out", str(tmp_path / "o"), "--no-figures"]):
        assert main(args) == 2, args
        one_error_line(capsys.readouterr().err, key)
    assert not (tmp_path / "o").exists() and leftovers(tmp_path) == []


SAMPLED = """
[[groups]]
name = "g"
vehicles = 2
headspace_gal = 10.5
"""


@pytest.mark.parametrize("group, key", [
    ('canister_g = 80.0\ntank_gal = { dist = "normal", mean = 15, sdev = 2 }\nfill_fraction = 0.4',
     "groups[0].tank_gal.sdev: unknown key (did you mean 'sd'?)"),
    ('canister_g = { dist = "uniform", low = 40.0, hihg = 90.0 }',
     "groups[0].canister_g.hihg: unknown key (did you mean 'high'?)"),
    ('canister_g = 80.0\ntank_gal = { dist = "lognormal", mean = 15, sd = 1e300 }\n'
     'fill_fraction = 0.4', "groups[0].tank_gal.sd"),
    ("canister_g = 80.0\naverage_capacity_g = 1e308", "groups[0].average_capacity_g"),
])
def test_group_values_are_keyed_lines(tmp_path, capsys, group, key):
    _both(tmp_path, _scenario(tmp_path, SAMPLED.replace('vehicles', group + '\nvehicles')),
          capsys, key)


@pytest.mark.parametrize("environment, key", [
    ("diurnal = { minf = 65.0, max_f = 105.0 }",
     "environment.diurnal.minf: unknown key (did you mean 'min_f'?)"),
])
def test_environment_tables_name_the_unknown_key(tmp_path, capsys, environment, key):
    _both(tmp_path, _scenario(tmp_path, environment=environment), capsys, key)


@pytest.mark.parametrize("events, key", [
    ('[[events]]\ntype = "park"\nhour = 24\n',
     "events[0].hour: unknown key (did you mean 'hours'?)"),
    ('[[events]]\ntype = "park"\nhours = 100000000\n', "events[0].hours"),
    ('[[events]]\ntype = "park"\nhours = 9223372036854775807\n', "events[0].hours"),
    ('[[events]]\ntype = "park"\nhours = 87600\n[[events]]\ntype = "park"\nhours = 24\n',
     "events"),
])
def test_events_are_bounded_and_keyed(tmp_path, capsys, events, key):
    _both(tmp_path, _scenario(tmp_path, events=events), capsys, key)


@pytest.mark.parametrize("name", ['"b\\n"', '"b\\n\\n"'])
def test_a_trailing_newline_in_a_name_is_refused(tmp_path, capsys, name):
    path = tmp_path / "n.toml"
    from .conftest import scenario_text

    path.write_text(scenario_text("", name="PLACEHOLDER").replace('"PLACEHOLDER"', name))
    assert main(["validate", str(path)]) == 2
    one_error_line(capsys.readouterr().err, "scenario.name")
    groups = SAMPLED.replace('"g"', name) + "canister_g = 80.0\n"
    assert main(["validate", str(_scenario(tmp_path, groups))]) == 2
    one_error_line(capsys.readouterr().err, "groups[0].name")


def _table(tmp_path, text: str, suffix="csv"):
    path = tmp_path / f"v.{suffix}"
    if suffix == "csv":
        path.write_text(text)
    groups = f'[[groups]]\nname = "m"\ntable = "v.{suffix}"\n'
    return _scenario(tmp_path, groups), path


def test_ids_that_read_alike_keep_their_text(tmp_path):
    scenario, _ = _table(tmp_path, "vehicle_id,canister_g,headspace_gal\n+5,100,10\n5,90,12\n")
    out = tmp_path / "o"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    import pandas as pd

    for table in ("vehicles", "vehicle_daily"):
        ids = pd.read_parquet(out / f"{table}.parquet")["vehicle_id"]
        assert list(dict.fromkeys(ids)) == ["+5", "5"], table
        assert not ids.duplicated().any() if table == "vehicles" else True


def test_a_lone_signed_id_stays_as_written(tmp_path):
    scenario, _ = _table(tmp_path, "vehicle_id,canister_g,headspace_gal\n+5,100,10\n")
    out = tmp_path / "o"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    import pandas as pd

    assert pd.read_parquet(out / "vehicles.parquet")["vehicle_id"].tolist() == ["+5"]


def test_plain_integer_ids_that_collide_are_refused_with_their_rows(tmp_path, capsys):
    import pandas as pd

    path = tmp_path / "v.parquet"
    pd.DataFrame({"vehicle_id": [5, 7, 5], "canister_g": [100.0, 90, 80],
                  "headspace_gal": [10.0, 10, 10]}).to_parquet(path)
    scenario, _ = _table(tmp_path, "", "parquet")
    assert main(["validate", str(scenario)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "vehicle_id")
    assert "rows 2 and 4" in err


def test_a_parquet_index_column_is_read_as_the_column_it_names(tmp_path):
    import pandas as pd

    pd.DataFrame({"vehicle_id": [7558, 7001, 42], "canister_g": [100.0, 90, 80],
                  "headspace_gal": [10.0, 12, 11]}).set_index("vehicle_id").to_parquet(
        tmp_path / "v.parquet")
    scenario, _ = _table(tmp_path, "", "parquet")
    out = tmp_path / "o"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
    vehicles = pd.read_parquet(out / "vehicles.parquet")
    assert vehicles["vehicle_id"].tolist() == [7558, 7001, 42]
    assert vehicles.set_index("vehicle_id").loc[7001, "headspace_gal"] == 12.0


def test_a_uint64_id_past_int64_is_one_keyed_line(tmp_path, capsys):
    import numpy as np
    import pandas as pd

    pd.DataFrame({"vehicle_id": np.array([1, 2**63], dtype=np.uint64),
                  "canister_g": [100.0, 90], "headspace_gal": [10.0, 10]}).to_parquet(
        tmp_path / "v.parquet")
    scenario, _ = _table(tmp_path, "", "parquet")
    _both(tmp_path, scenario, capsys, "vehicle_id")


def test_a_named_pipe_is_refused_by_every_command(tmp_path, capsys):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    for args in (["validate", str(fifo)], ["sweep", str(fifo), "--out", str(tmp_path / "o")],
                 ["run", str(fifo), "--out", str(tmp_path / "o")]):
        done = subprocess.run([sys.executable, "-m", "fleetsim.cli", *args], env=ENV,
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, (args, done.stderr)
        one_error_line(done.stderr, "named pipe")


@pytest.mark.parametrize("name, body", [
    ("manifest-not-json", lambda out: (out / "manifest.json").write_text("{not json")),
    ("no-scenario", lambda out: (out / "manifest.json").write_text('{"fleetsim_version": 1}')),
    ("truncated", lambda out: (out / "comparison.parquet").write_bytes(
        (out / "comparison.parquet").read_bytes()[:100])),
])
def test_show_on_a_broken_folder_is_one_line(tmp_path, capsys, name, body):
    _, out = _run(tmp_path, figures=False)
    body(out)
    capsys.readouterr()
    assert main(["show", str(out)]) == 2
    one_error_line(capsys.readouterr().err, "RUN_DIR")


def test_a_bad_scheduler_address_is_one_keyed_line(tmp_path, capsys):
    scenario = small(tmp_path)
    assert main(["run", str(scenario), "--engine", "dask", "--scheduler", "notaurl",
                 "--out", str(tmp_path / "o")]) == 2
    one_error_line(capsys.readouterr().err, "--scheduler")


@pytest.mark.parametrize("call, name, error", [
    (lambda p: __import__("fleetsim").load_scenario(None), "path", TypeError),
    (lambda p: __import__("fleetsim").parse_scenario(b"x"), "text", TypeError),
    (lambda p: __import__("fleetsim").run(small(p), p / "o", engine="dask", scheduler=5),
     "scheduler", TypeError),
])
def test_api_arguments_of_the_wrong_type_are_named(tmp_path, call, name, error):
    from fleetsim.errors import FleetsimInputError

    with pytest.raises(FleetsimInputError, match=rf"^{name}") as caught:
        call(tmp_path)
    assert isinstance(caught.value, error)


def test_usage_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["run"])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    one_error_line(err, "--help")


def test_a_sweep_point_that_sets_a_key_twice_is_refused(tmp_path, capsys):
    base = small(tmp_path)
    sweep = tmp_path / "sw.toml"
    sweep.write_text(f'[sweep]\nname = "sw"\nbase = "{base.name}"\nmode = "list"\n'
                     '[[points]]\n"fuel.rvp_psi" = 7.0\nfuel = {{ rvp_psi = 11.0 }}\n'
                     .replace("{{", "{").replace("}}", "}"))
    for args in (["validate", str(sweep)], ["sweep", str(sweep), "--out", str(tmp_path / "o")]):
        assert main(args) == 2
        err = capsys.readouterr().err
        one_error_line(err, "points[0]")
        assert "fuel.rvp_psi" in err


@pytest.mark.parametrize("body, key", [
    ('[sweep]\nname = "sw"\nbase = "BASE"\n[grids]\n"fuel.rvp_psi" = [7.0]\n',
     "grids: unknown key (did you mean 'grid'?)"),
    ('[sweep]\nnmae = "sw"\nbase = "BASE"\n[grid]\n"fuel.rvp_psi" = [7.0]\n',
     "sweep.nmae: unknown key (did you mean 'name'?)"),
    ('[sweep]\nname = "sw"\nbase = "missing.toml"\n[grid]\n"fuel.rvp_psi" = [7.0]\n',
     "relative to the sweep file"),
])
def test_sweep_files_name_the_unknown_key_first(tmp_path, capsys, body, key):
    base = small(tmp_path)
    sweep = tmp_path / "sw.toml"
    sweep.write_text(body.replace("BASE", base.name))
    assert main(["validate", str(sweep)]) == 2
    one_error_line(capsys.readouterr().err, key)


def test_library_warnings_are_not_fleetsim_warnings(capsys):
    import warnings

    from fleetsim.cli import _OneLineWarnings

    show = _OneLineWarnings()
    show(RuntimeWarning("overflow encountered in exp"), RuntimeWarning, "x.py", 1)
    assert capsys.readouterr().err == ""
    from fleetsim.errors import FleetsimWarning

    show(FleetsimWarning("groups[0].x: doubtful"), FleetsimWarning, "x.py", 1)
    assert capsys.readouterr().err == "fleetsim: warning: groups[0].x: doubtful\n"
    warnings.resetwarnings()


def test_ctrl_c_before_the_command_starts_is_one_line(tmp_path):
    """SIGINT at the very start (before main() took its signals over): one line, exit 130."""
    code = ("import os, signal, sys; sys.argv = ['fleetsim', 'validate', sys.argv[1]]; "
            "import fleetsim.cli as c; real = c.one_thread_by_default; "
            "c.one_thread_by_default = lambda: (os.kill(os.getpid(), signal.SIGINT), real()); "
            "c.console()")
    done = subprocess.run([sys.executable, "-c", code, str(small(tmp_path))], env=ENV,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().count("\n") == 0 and "Traceback" not in done.stderr


def test_show_never_reads_a_named_pipe_in_a_run_folder(tmp_path):
    _, out = _run(tmp_path, figures=False)
    (out / "comparison.parquet").unlink()
    os.mkfifo(out / "comparison.parquet")
    done = subprocess.run([sys.executable, "-m", "fleetsim.cli", "show", str(out)], env=ENV,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    one_error_line(done.stderr, "RUN_DIR")


def test_the_aggregate_published_capacity_is_bounded_like_a_canister(tmp_path, capsys):
    _both(tmp_path, _scenario(tmp_path, extra="[aggregate]\npublished_capacity_g = 1e308\n"),
          capsys, "aggregate.published_capacity_g")


def test_run_sweep_names_its_argument(tmp_path):
    import fleetsim

    with pytest.raises(TypeError, match="^sweep: "):
        fleetsim.run_sweep(None)


def test_the_first_signal_makes_the_command_ignore_the_next(tmp_path):
    """The window the flaky second-signal test fell into: between a first Ctrl-C and the
    cleanup's own hold, a second one could cut the cleanup short. Now the first one's handler
    ignores both signals before the command unwinds at all."""
    from fleetsim import cli
    from fleetsim.interrupts import Interrupted

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with pytest.raises(Interrupted) as caught:
            cli._on_signal(signal.SIGINT, None)
        assert caught.value.signum == signal.SIGINT
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
