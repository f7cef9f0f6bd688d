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
    from fleetsim.plot import _drawn_note

    # nine panels a figure (outputs.md): the whole fleet's and eight of the 41 model years
    groups = [WHOLE_FLEET, *[f"cars/MY{y}" for y in range(1980, 2021)]]  # 41 model years
    note = _drawn_note(groups)
    assert "8 of 41 groups drawn" in note and "whole fleet" in note
    assert _drawn_note([f"g{i}" for i in range(12)]).startswith(" (9 of 12 groups")
    assert _drawn_note(["a", "b"]) == ""


def test_figures_in_pdf_and_svg_open_and_the_manifest_lists_them(tmp_path, capsys):
    import xml.etree.ElementTree as ET

    from PIL import Image
    from pypdf import PdfReader

    from fleetsim.io.folders import not_a_run_folder

    out = tmp_path / "run"
    assert main(["run", str(small(tmp_path)), "--out", str(out), "--figure-format",
                 "png,pdf,svg", "--dpi", "300"]) == 0
    names = ("tvg_tvv_curves", "normalized_curves", "daily_tvv_by_method", "load_traces")
    manifest = __import__("json").loads((out / "manifest.json").read_text())
    for name in names:
        pdf = PdfReader(out / "figures" / f"{name}.pdf")
        assert len(pdf.pages) == 1 and pdf.pages[0].mediabox.width > 100
        assert ET.parse(out / "figures" / f"{name}.svg").getroot().tag.endswith("svg")
        with Image.open(out / "figures" / f"{name}.png") as png:
            # 300 dots per inch of a figure whose size is in inches: the width a multiple of
            # 300 within a pixel (a 5.2-inch panel, three to a row at most)
            assert png.size[0] >= 5.2 * 300 - 1
        for fmt in ("png", "pdf", "svg"):
            assert f"figures/{name}.{fmt}" in manifest["files_sha256"]
    capsys.readouterr()
    assert main(["plot", str(out), "--figure-format", "svg"]) == 0
    assert sorted(p.suffix for p in (out / "figures").iterdir()) == [".svg"] * 4
    assert not_a_run_folder(out) is None


@pytest.mark.parametrize("args, key", [
    (["--figure-format", "gif"], "--figure-format"),
    (["--figure-format", "png,"], "--figure-format"),
    (["--dpi", "10"], "--dpi"),
])
def test_bad_figure_options_are_one_keyed_line(tmp_path, capsys, args, key):
    assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / "o"), *args]) == 2
    one_error_line(capsys.readouterr().err, key)
    assert not (tmp_path / "o").exists()


def _under_a_terminal(args, cwd) -> str:
    """What a command writes to its terminal's stderr (a pseudo-terminal), and its status."""
    import os
    import pty
    import select

    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "fleetsim.cli", *map(str, args)], cwd=cwd,
                            env=ENV, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        ready, _, _ = select.select([master], [], [], 1.0)
        if ready:
            try:
                data = os.read(master, 1 << 16)
            except OSError:  # the child closed its end
                break
            if not data:
                break
            chunks.append(data)
        elif proc.poll() is not None:
            break
    proc.wait(timeout=300)
    os.close(master)
    assert proc.returncode == 0
    return b"".join(chunks).decode(errors="replace")


def test_an_agents_run_shows_its_progress_within_the_chunk(tmp_path):
    """20,000 SimPy agents in one chunk: the bar moves as the hours are struck, not only once
    the chunk is done (at least five distinct values before the end)."""
    import re

    path = tmp_path / "ag.toml"
    path.write_text('[scenario]\nname = "ag"\nengine = "agents"\ndays = 3\n[environment]\n'
                    'diurnal = { min_f = 65.0, max_f = 105.0 }\n[fuel]\nrvp_psi = 9.0\n'
                    '[[groups]]\nname = "g"\nvehicles = 20000\nheadspace_gal = 10.5\n'
                    'canister_g = { dist = "uniform", low = 40.0, high = 90.0 }\n')
    err = _under_a_terminal(["run", path, "--out", tmp_path / "o", "--no-figures"], tmp_path)
    shown = [float(v) for v in re.findall(r"(\d+\.\d)%", err)]
    before_end = {v for v in shown if v < 100.0}
    assert len(before_end) >= 5, err[-2000:]


def test_a_sweep_shows_each_point_under_a_terminal(tmp_path):
    import re

    sweep = _sweep(tmp_path, small(tmp_path))
    err = _under_a_terminal(["sweep", sweep, "--out", tmp_path / "sw", "--no-figures"], tmp_path)
    assert re.search(r"point 1/2 \{\"fuel.rvp_psi\": 7.0\}", err), err[-1000:]
    assert re.search(r"point 2/2 \{\"fuel.rvp_psi\": 11.5\}", err), err[-1000:]
    assert "left" in err  # the estimate of the time left


def test_panels_leave_no_blank_where_a_grid_can_avoid_it_and_fits_draw_on_top():
    from fleetsim.plot import _ORDER, panel_columns

    for n, blank in ((1, 0), (2, 0), (3, 0), (4, 0), (5, 1), (6, 0), (8, 0), (9, 0)):
        assert -n % panel_columns(n) == blank, n
    assert panel_columns(4) == 2  # the e77 runs' three groups and the whole fleet: 2 x 2
    # a fitted line is drawn over the curve it fits (dashed, so both are seen)
    for fit in ("fit", "fit-slope1"):
        assert _ORDER.index(fit) > max(_ORDER.index("weighted"), _ORDER.index("normalized"))
