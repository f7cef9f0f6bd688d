"""What a modeller meets: errors that say which command takes a file, a closed pipe that is not
an error, and the Python API's `open_run`, `run_sweep` and `totals`."""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pytest

import fleetsim
from fleetsim.cli import main

from .conftest import ROOT, SCENARIOS
from .test_safety import ENV, one_error_line, small


def _sweep(tmp_path, base):
    path = tmp_path / "sw.toml"
    path.write_text(f'[sweep]\nname = "sw"\nbase = "{base.name}"\n[grid]\n'
                    '"fuel.rvp_psi" = [7.0, 11.5]\n')
    return path


def test_run_on_a_sweep_file_names_the_sweep_command(tmp_path, capsys):
    sweep = _sweep(tmp_path, small(tmp_path))
    assert main(["run", str(sweep), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "sweep file")
    assert f"fleetsim sweep {sweep}" in err


def test_sweep_on_a_scenario_file_names_the_run_command(tmp_path, capsys):
    scenario = small(tmp_path)
    assert main(["sweep", str(scenario), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "scenario file")
    assert f"fleetsim run {scenario}" in err


def test_show_and_open_run_on_a_sweep_folder_say_what_it_is(tmp_path, capsys):
    sweep = _sweep(tmp_path, small(tmp_path))
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "sw"), "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["show", str(tmp_path / "sw")]) == 2
    err = capsys.readouterr().err
    one_error_line(err, "sweep folder")
    assert "runs/point-000" in err
    with pytest.raises(fleetsim.FleetsimInputError, match="sweep folder"):
        fleetsim.open_run(tmp_path / "sw")


def test_show_into_a_closed_pipe_exits_quietly(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(small(tmp_path)), "--out", str(out), "--no-figures"]) == 0
    done = subprocess.run(f"'{sys.executable}' -m fleetsim.cli show '{out}' | head -1",
                          shell=True, env=ENV, capture_output=True, text=True, timeout=120,
                          executable="/bin/bash")
    assert done.stdout.startswith("fleetsim run s:")
    assert done.stderr == ""
    status = subprocess.run(f"set -o pipefail; '{sys.executable}' -m fleetsim.cli show '{out}' "
                            "| head -1 > /dev/null", shell=True, env=ENV, timeout=120,
                            executable="/bin/bash")
    assert status.returncode == 0


def test_open_run_gives_back_what_run_returned(tmp_path):
    result = fleetsim.run(SCENARIOS / "mixed-cars-pickups.toml", tmp_path / "m", figures=False)
    again = fleetsim.open_run(tmp_path / "m")
    assert type(again) is type(result)
    pd.testing.assert_frame_equal(again.summary, result.summary, check_dtype=False)
    pd.testing.assert_frame_equal(again.comparison, result.comparison)
    assert again.scenario.sha256 == result.scenario.sha256
    assert again.scenario.name == "mixed-cars-pickups"
    with pytest.raises(TypeError, match="^path"):
        fleetsim.open_run(5)
    with pytest.raises(fleetsim.FleetsimInputError, match="not a fleetsim run folder"):
        fleetsim.open_run(tmp_path)


def test_totals_is_none_without_a_population(tmp_path):
    result = fleetsim.run(small(tmp_path), tmp_path / "o", figures=False)
    assert result.totals is None
    assert fleetsim.open_run(tmp_path / "o").totals is None


def test_run_sweep_runs_a_sweep_from_python(tmp_path):
    sweep = _sweep(tmp_path, small(tmp_path))
    result = fleetsim.run_sweep(sweep, tmp_path / "sw", figures=False)
    assert sorted(result.summary["fuel__rvp_psi"].unique()) == [7.0, 11.5]
    assert (tmp_path / "sw" / "summary.parquet").is_file()


def test_reconstruct_writes_into_the_current_folder_by_default(tmp_path, monkeypatch, capsys):
    record = ROOT / "scenarios" / "data" / "shed_record_example.csv"
    monkeypatch.chdir(tmp_path)
    assert main(["reconstruct", str(record), "--rvp-psi", "10", "--headspace-gal", "10.5",
                 "--canister-g", "172"]) == 0
    assert (tmp_path / "shed_record_example-tvg-tvv" / "shed_points.parquet").is_file()
    assert not (record.parent / "shed_record_example-tvg-tvv").exists()
    assert "Wrote shed_record_example-tvg-tvv" in capsys.readouterr().out


def test_run_help_counts_the_hourly_columns_of_the_schema(capsys):
    from fleetsim.io.schema import schema

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    columns = len(schema("vehicle_hourly", "").names)
    assert columns == 9  # vehicle_id, group, hour, day, hour_id, tvg_g, tvv_g, backpurge_g, load_g
    assert f"{columns} columns" in capsys.readouterr().out.replace("\n", " ").replace("  ", " ")


def test_validate_and_run_print_the_same_keyed_warnings(tmp_path, capsys):
    """docs/conventions.md's warning format, with its section: the same lines from both."""
    import re

    from .test_safety import small as small_scenario

    path = small_scenario(tmp_path, extra="")
    text = path.read_text().replace("rvp_psi = 10.0", "rvp_psi = 10.0\nethanol_pct = 20.0")
    text = text.replace("[canister]\n", "[canister]\ninitial_load_g = 500.0\n")
    path.write_text(text)
    assert main(["validate", str(path)]) == 0
    validated = capsys.readouterr().err.splitlines()
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    ran = capsys.readouterr().err.splitlines()
    assert sorted(validated) == sorted(ran) and len(ran) == 2, (validated, ran)
    for line in ran:
        assert re.match(r"fleetsim: warning: (fuel|canister)\.[a-z_]+: ", line), line
    assert any(line.startswith("fleetsim: warning: fuel.ethanol_pct: 20 % is above E15")
               for line in ran)


def test_a_figure_title_counts_the_scenarios_groups_not_the_fleet_row():
    from fleetsim.config import WHOLE_FLEET
    from fleetsim.plot import MAX_PANELS, _drawn_note

    groups = [WHOLE_FLEET, *[f"cars/MY{y}" for y in range(1980, 2021)]]  # 41 model years
    note = _drawn_note(groups)
    assert f"{MAX_PANELS - 1} of 41 groups drawn" in note and "whole fleet" in note
    assert _drawn_note([f"g{i}" for i in range(12)]).startswith(f" ({MAX_PANELS} of 12 groups")
    assert _drawn_note(["a", "b"]) == ""
