"""Tier 3: whole runs through the CLI and the Python API; the run folder's guarantees."""

import json
import os
import re
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given
from hypothesis import strategies as st

import fleetsim
from fleetsim.cli import main
from fleetsim.io.schema import TABLES, constant_text
from fleetsim.scenario import parse_scenario
from fleetsim.summary_text import summary_text

from .conftest import ROOT, SCENARIOS, scenario_text

BUNDLED = sorted(SCENARIOS.glob("*.toml"))
PARQUET = ("vehicles", "vehicle_daily", "fleet_hourly", "curves", "fits", "comparison", "traces")


@pytest.fixture(scope="module")
def bundled_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for path in BUNDLED:
        target = root / path.stem
        assert main(["run", str(path), "--out", str(target)]) == 0
        out[path.stem] = target
    return out


def test_bundled_runs_write_every_file(bundled_runs):
    for target in bundled_runs.values():
        for name in PARQUET:
            df = pd.read_parquet(target / f"{name}.parquet")
            assert list(df.columns) == [c[0] for c in TABLES[name]]
        assert (target / "cumtvvcoeffs.csv").is_file()
        for png in ("tvg_tvv_curves.png", "normalized_curves.png", "daily_tvv_by_method.png",
                    "load_traces.png"):
            assert (target / "figures" / png).stat().st_size > 10_000
        manifest = json.loads((target / "manifest.json").read_text())
        assert manifest["row_counts"]["vehicles"] == manifest["vehicles"]
        assert set(manifest["files_sha256"]) >= {f"{n}.parquet" for n in PARQUET}
        # The run's phases, one after another, make up its time (each rounded to 1 ms).
        seconds = manifest["seconds"]
        assert list(seconds) == ["simulation", "analysis", "figures", "total"]
        assert min(seconds.values()) >= 0 and seconds["figures"] > 0  # figures on
        parts = seconds["simulation"] + seconds["analysis"] + seconds["figures"]
        assert abs(parts - seconds["total"]) <= 0.002


def test_mass_balance_per_vehicle_in_every_bundled_run(bundled_runs):
    for name, target in bundled_runs.items():
        d = pd.read_parquet(target / "vehicle_daily.parquet")
        # (group, vehicle_id) is the key: table groups keep their own ids, and e77-nonideal's
        # tier1 and pre-enhanced groups are the same Table 5 tests.
        by = d.groupby(["group", "vehicle_id"])
        lhs = by["tvg_g"].sum()
        last = d.loc[by["day"].idxmax()].set_index(["group", "vehicle_id"])
        start = pd.read_parquet(target / "vehicles.parquet").set_index(
            ["group", "vehicle_id"])["initial_load_g"].reindex(lhs.index)
        lhs = lhs + start  # the canister's load at day 1 (after any spin-up days)
        rhs = (by["tvv_g"].sum() + by["backpurge_g"].sum() + by["drive_purge_g"].sum()
               + last["load_end_g"])
        np.testing.assert_allclose(lhs, rhs, rtol=1e-9, err_msg=name)


def test_units_in_field_metadata_and_version_in_schema(bundled_runs):
    schema = pq.read_schema(bundled_runs["e77-ideal"] / "vehicle_daily.parquet")
    assert schema.field("tvv_g").metadata[b"unit"] == b"g"
    assert schema.field("day").metadata[b"unit"] == b"day"
    assert schema.metadata[b"fleetsim_version"] == fleetsim.__version__.encode()
    manifest = json.loads((bundled_runs["e77-ideal"] / "manifest.json").read_text())
    assert schema.metadata[b"scenario_sha256"].decode() == manifest["scenario_sha256"]


def test_same_seed_gives_byte_identical_parquet(tmp_path):
    path = SCENARIOS / "moves-ld-2010-5day.toml"
    a, b = tmp_path / "a", tmp_path / "b"
    fleetsim.run(path, a, figures=False)
    fleetsim.run(path, b, figures=False, chunk_size=3_001)  # chunking changes nothing either
    for name in PARQUET:
        assert (a / f"{name}.parquet").read_bytes() != b"" and (
            (a / f"{name}.parquet").read_bytes() == (b / f"{name}.parquet").read_bytes()), name


def test_existing_folder_needs_force(tmp_path, capsys):
    path = str(SCENARIOS / "mixed-cars-pickups.toml")
    out = tmp_path / "o"
    assert main(["run", path, "--out", str(out), "--no-figures"]) == 0
    stamp = (out / "manifest.json").read_text()
    assert main(["run", path, "--out", str(out), "--no-figures"]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert (out / "manifest.json").read_text() == stamp
    assert main(["run", path, "--out", str(out), "--force", "--no-figures"]) == 0


def test_failed_run_leaves_nothing(tmp_path, monkeypatch):
    import fleetsim.analysis.report as report

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(report, "compare", boom)
    out = tmp_path / "o"
    with pytest.raises(RuntimeError):
        fleetsim.run(SCENARIOS / "mixed-cars-pickups.toml", out, figures=False)
    assert list(tmp_path.iterdir()) == []


def test_failed_forced_run_keeps_the_old_folder(tmp_path, monkeypatch):
    import fleetsim.analysis.report as report

    out = tmp_path / "o"
    fleetsim.run(SCENARIOS / "mixed-cars-pickups.toml", out, figures=False)
    before = (out / "vehicles.parquet").read_bytes()
    monkeypatch.setattr(report, "compare", lambda *a: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        fleetsim.run(SCENARIOS / "mixed-cars-pickups.toml", out, figures=False, force=True)
    assert (out / "vehicles.parquet").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_python_api_returns_dataframes():
    result = fleetsim.run(SCENARIOS / "e77-ideal.toml", figures=False)
    assert isinstance(result.vehicle_daily, pd.DataFrame)
    assert set(result.fleet_hourly["method"]) == {"per-vehicle", "aggregate", "aggregate-fit"}
    assert len(result.vehicles) == 9 + 23 + 18
    assert list(result.summary["group"]) == ["pre-enhanced", "tier1", "tier2"]


def test_agents_engine_through_the_cli_matches_vectorized(tmp_path):
    path = str(SCENARIOS / "e77-nonideal.toml")
    assert main(["run", path, "--out", str(tmp_path / "v"), "--no-figures"]) == 0
    assert main(["run", path, "--out", str(tmp_path / "a"), "--engine", "agents",
                 "--no-figures"]) == 0
    for name in ("vehicle_daily", "fleet_hourly", "comparison"):
        v = pd.read_parquet(tmp_path / "v" / f"{name}.parquet")
        a = pd.read_parquet(tmp_path / "a" / f"{name}.parquet")
        num = v.select_dtypes("number").columns
        np.testing.assert_allclose(a[num].to_numpy(float), v[num].to_numpy(float), rtol=1e-9,
                                   atol=1e-12)


def test_hourly_vehicle_rows_add_up_to_the_daily_rows(tmp_path):
    text = scenario_text().replace("vehicles = 1", "vehicles = 7")
    (tmp_path / "s.toml").write_text(text)
    for engine in ("vectorized", "agents"):
        out = tmp_path / engine
        assert main(["run", str(tmp_path / "s.toml"), "--out", str(out), "--hourly-vehicles",
                     "--engine", engine, "--no-figures"]) == 0
        hourly = pd.read_parquet(out / "vehicle_hourly.parquet")
        daily = pd.read_parquet(out / "vehicle_daily.parquet")
        assert len(hourly) == 7 * 72
        sums = hourly.groupby(["vehicle_id", "day"])[["tvg_g", "tvv_g", "backpurge_g"]].sum()
        d = daily.set_index(["vehicle_id", "day"])[["tvg_g", "tvv_g", "backpurge_g"]]
        np.testing.assert_allclose(sums.to_numpy(), d.loc[sums.index].to_numpy(), rtol=1e-9,
                                   atol=1e-12)


def test_summary_is_printed(tmp_path, capsys):
    assert main(["run", str(SCENARIOS / "e77-ideal.toml"), "--out", str(tmp_path / "o"),
                 "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "fleetsim run e77-ideal: 50 vehicles" in out
    assert "TVG g/veh" in out and "per-vehicle" in out and "aggregate" in out


def test_counts_read_in_the_singular_for_one(tmp_path, capsys):
    """One vehicle in one group: "1 vehicle in 1 group", in the run's summary and in
    validate's line (issue 12: "1 groups" should read "1 group")."""
    path = tmp_path / "one.toml"
    path.write_text(scenario_text(name="one", days=2))
    assert main(["validate", str(path)]) == 0
    assert "1 group, 1 vehicle, 48 clock hours" in capsys.readouterr().out
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    assert "fleetsim run one: 1 vehicle in 1 group, 48 park hours" in capsys.readouterr().out


def test_docs_outputs_is_generated_from_the_schema():
    from fleetsim.io.schema import markdown

    assert (SCENARIOS.parent / "docs" / "outputs.md").read_text() == markdown()


def test_chunk_size_changes_no_byte_with_per_vehicle_fuel_and_backpurge(tmp_path):
    group = """
[[groups]]
name = "mixed-fuel"
vehicles = 9000
tank_gal = { dist = "normal", mean = 18.0, sd = 4.0, min = 6.0 }
canister_g = { dist = "lognormal", mean = 120.0, sd = 30.0 }
capacity_fraction = { dist = "uniform", low = 0.3, high = 1.2 }
rvp_psi = { dist = "uniform", low = 7.0, high = 11.0 }
ethanol_pct = { dist = "empirical", values = [0.0, 10.0, 15.0] }
backpurge_fraction = { dist = "uniform", low = 0.1, high = 0.5 }
tank_canister_correlation = 0.5

[[groups]]
name = "second"
weight = 0.5
vehicles = 5000
tank_gal = 15.0
canister_g = 100.0
"""
    (tmp_path / "s.toml").write_text(scenario_text(group, days=2))
    scenario = fleetsim.load_scenario(tmp_path / "s.toml")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the E15 share warns, as it should
        fleetsim.run(scenario, tmp_path / "a", figures=False)
        fleetsim.run(scenario, tmp_path / "b", figures=False, chunk_size=4096)
    for name in PARQUET:
        assert (tmp_path / "a" / f"{name}.parquet").read_bytes() == (
            tmp_path / "b" / f"{name}.parquet").read_bytes(), name


def test_plot_command_redraws_figures(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(SCENARIOS / "mixed-cars-pickups.toml"), "--out", str(out),
                 "--no-figures"]) == 0
    assert not (out / "figures").exists()
    assert main(["plot", str(out)]) == 0
    assert (out / "figures" / "tvg_tvv_curves.png").stat().st_size > 10_000
    assert main(["plot", str(tmp_path)]) == 2
    assert "is not a fleetsim run folder" in capsys.readouterr().err


def test_progress_bar_appears_on_long_runs():
    import io

    from fleetsim.progress import Progress

    stream = io.StringIO()
    bar = Progress(10, "run", enabled=True, delay_s=0.0, stream=stream)
    bar.advance(5)
    bar.close()
    assert " 50.0%" in stream.getvalue() and stream.getvalue().endswith("\n")
    quiet = io.StringIO()
    Progress(10, "run", enabled=True, delay_s=60.0, stream=quiet).advance(10)
    assert quiet.getvalue() == ""


def test_every_figure_of_every_bundled_scenario(bundled_runs):
    for name, target in bundled_runs.items():
        pngs = {p.name for p in (target / "figures").glob("*.png")}
        assert {"tvg_tvv_curves.png", "normalized_curves.png", "daily_tvv_by_method.png",
                "load_traces.png"} <= pngs, name
        if name == "az-july-2020-cars":
            assert (target / "figures" / "model_years.png").stat().st_size > 10_000
            assert (target / "cumtvvcoeffs_moves.csv").is_file()


def test_command_line_conventions(capsys):
    import pytest as _pytest

    with _pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.startswith("fleetsim ")
    with _pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "evaporative emissions" in text and "thin" not in text
    with _pytest.raises(SystemExit):
        main(["reconstruct", "--help"])
    text = capsys.readouterr().out
    for unit in ("[psi]", "[gal]", "[g]", "[inHg]"):
        assert unit in text


@given(st.text(max_size=12), st.integers(0, 40))
def test_constant_text_is_n_copies_of_the_string(value, n):
    column = constant_text(value, n)
    column.validate(full=True)
    assert column.equals(pa.array([value] * n, type=pa.string()))


def _drawn_figures(bundled_runs, monkeypatch):
    """(path, figure, renderer) of every figure of every bundled run, drawn as saved."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from fleetsim import plot

    figures = []
    monkeypatch.setattr(plot, "_write", lambda fig, path: figures.append((path, fig)))
    for run in bundled_runs.values():
        plot.plot_run(run)
    assert len(figures) >= 4 * len(bundled_runs)
    for path, fig in figures:
        canvas = FigureCanvasAgg(fig)  # pyplot's canvas went with plt.close
        canvas.draw()
        yield path, fig, canvas.get_renderer()


def test_figure_titles_zooms_and_legends_cover_nothing(bundled_runs, monkeypatch):
    """Every figure of every bundled run, as saved: the figure's title overlaps no panel (its
    title and ticks included); the legends of the curves and of the daily TVV lie on no panel's
    plotting area and clear of the axis labels; in the TVG–TVV curves every point of every
    curve lies outside the panel's zoom (ticks and title included). Display coordinates, as
    drawn."""
    for path, fig, renderer in _drawn_figures(bundled_runs, monkeypatch):
        panels = [ax for ax in fig.axes if ax.get_visible()]
        if fig._suptitle is not None:  # (matplotlib keeps the figure's title there)
            title = fig._suptitle.get_window_extent(renderer)
            for ax in panels:
                assert not title.overlaps(ax.get_tightbbox(renderer)), (path, ax.get_title())
        if Path(path).name in ("tvg_tvv_curves.png", "daily_tvv_by_method.png"):
            legend = panels[0].get_legend().get_window_extent(renderer)
            for ax in panels:  # under its panel: on no plotting area, clear of the axis label
                assert not legend.overlaps(ax.get_window_extent(renderer)), (path, ax)
                assert not legend.overlaps(ax.xaxis.label.get_window_extent(renderer)), path
        if Path(path).name != "tvg_tvv_curves.png":
            continue
        for ax in panels:
            zoom = ax.child_axes[0].get_tightbbox(renderer)
            for line in ax.lines:
                xy = ax.transData.transform(np.column_stack(line.get_data()).astype(float))
                inside = ((xy[:, 0] > zoom.x0) & (xy[:, 0] < zoom.x1)
                          & (xy[:, 1] > zoom.y0) & (xy[:, 1] < zoom.y1))
                assert not inside.any(), (path, ax.get_title(), line.get_label())


def test_figure_panels_lie_inside_the_figure_and_apart(bundled_runs, monkeypatch):
    """The fixed layout (plot.MARGIN_IN) leaves room for what tight_layout measured: every
    panel, its title, tick labels and axis labels (and its twin's) lie inside the figure, and
    no two panels' boxes overlap. Display coordinates, as drawn."""
    from matplotlib.transforms import Bbox

    for path, fig, renderer in _drawn_figures(bundled_runs, monkeypatch):
        cells: dict = {}
        for ax in (a for a in fig.axes if a.get_visible()):
            spec = ax.get_subplotspec()
            key = (spec.rowspan.start, spec.colspan.start)  # a twin shares its panel's cell
            cells.setdefault(key, []).append(ax.get_tightbbox(renderer))
        boxes = {key: Bbox.union(found) for key, found in cells.items()}
        page = fig.bbox
        for key, box in boxes.items():
            assert (box.x0 >= page.x0 - 1 and box.y0 >= page.y0 - 1 and box.x1 <= page.x1 + 1
                    and box.y1 <= page.y1 + 1), (path, key, box, page)
        keys = sorted(boxes)
        for i, a in enumerate(keys):
            for b in keys[i + 1:]:
                assert not boxes[a].overlaps(boxes[b]), (path, a, b)


def _hyperbola_values(row, x):
    """The hyperbola of a fits.parquet row at x, written out (MODEL.md §5), clamped at 0."""
    a, b, c, d, e, f = (row[k] for k in "ABCDEF")
    bxe = b * x + e
    disc = np.maximum(bxe * bxe - 4 * c * (a * x * x + d * x + f), 0.0)
    return np.maximum((-bxe + np.sqrt(disc)) / (2 * c), 0.0)


def test_every_fit_of_every_bundled_scenario_is_physical_with_c_fixed(bundled_runs):
    """Issue 21: over X from 0 to well past the group's largest TVG every fit starts at 0
    (within 0.05 g), never decreases and never rises faster than X; its C is the group's
    published set's, else 1.15; the published sets keep their shape and say what it does."""
    from fleetsim.physics.published import PUBLISHED_CURVES
    from fleetsim.scenario import load_scenario

    for stem, target in bundled_runs.items():
        fits = pd.read_parquet(target / "fits.parquet")
        curves = pd.read_parquet(target / "curves.parquet")
        groups = {g.name: g for g in load_scenario(SCENARIOS / f"{stem}.toml").groups}
        default = load_scenario(SCENARIOS / f"{stem}.toml").aggregate.published_curve
        for row in fits[fits.kind != "published"].to_dict("records"):
            reach = curves[curves.group == row["group"]].tvg_g.max() if row["kind"] != (
                "export") else curves.tvg_g.max()
            x = np.linspace(0.0, 3.0 * reach, 3001)
            y = _hyperbola_values(row, x)
            assert y[0] <= 0.05, (stem, row["group"], y[0])
            assert np.diff(y).min() >= -1e-9, (stem, row["group"])
            assert (np.diff(y) / np.diff(x)).max() <= 1 + 1e-9, (stem, row["group"])
            assert row["physical"] and row["tvv_at_0_g"] <= 0.05
            if row["kind"] == "export":
                continue
            g = groups[row["group"]]
            name = g.published_curve or default
            published = PUBLISHED_CURVES.get(name) if name else None
            assert row["C"] == (published.C if hasattr(published, "C") else 1.15), row
        for row in fits[fits.kind == "published"].to_dict("records"):
            x = np.linspace(0.0, row["physical_to_g"], 601)
            y = np.asarray(PUBLISHED_CURVES[row["curve_name"]](x))
            assert row["max_slope"] == pytest.approx((np.diff(y) / np.diff(x)).max(), rel=1e-9)


def test_the_summary_of_a_moves_fleet_fits_a_screen_and_show_prints_the_rest(tmp_path, capsys):
    """Issue 22: at most about 60 lines (the AZ run printed 236), one name per method, and
    `fleetsim show RUN --groups | --fits` for every group and every fit."""
    from .test_moves_fleet import fleet_text

    path = tmp_path / "mf.toml"
    path.write_text(fleet_text(n=3000, days=2, env='moves_zone = { state = "AZ", month = 7 }')
                    .replace("[fuel]", '[aggregate]\nconvention = "moves"\n[fuel]'))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert len(out.splitlines()) <= 60
    for label in ("per-vehicle", "aggregate-fit", "aggregate-published", "aggregate-fleetsim"):
        assert label in out
    for old in ("agg-fit", "agg (MOVES)", "MOVES (its curves)", "agg on fit"):
        assert old not in out
    assert main(["show", str(tmp_path / "o"), "--groups"]) == 0
    groups = capsys.readouterr().out
    n_groups = len(fleetsim.load_scenario(path).groups)
    assert sum(line.startswith("fleet/MY") for line in groups.splitlines()) >= n_groups
    assert main(["show", str(tmp_path / "o"), "--fits"]) == 0
    fits = capsys.readouterr().out
    # a wide table wraps into parts that repeat the labels: each fit once in the first part
    first = fits.split("\n\n")[0]
    assert sum(" free " in line for line in first.splitlines()) == n_groups
    assert max(map(len, fits.splitlines())) <= 100
    assert main(["show", str(tmp_path / "o")]) == 0
    assert capsys.readouterr().out.splitlines()[0] == out.splitlines()[0]
    assert main(["show", str(tmp_path)]) == 2


def test_population_gives_inventory_totals_in_kg_per_day(tmp_path):
    """Issue 22: totals = TVV per vehicle per day [g] × population / 1000, per group; the whole
    fleet's row is the sum of its groups' (inventory adds up)."""
    groups = textwrap.dedent("""
        [[groups]]
        name = "cars"
        vehicles = 40
        population = 250000
        headspace_gal = 10.5
        canister_g = { dist = "uniform", low = 40.0, high = 120.0 }
        [[groups]]
        name = "trucks"
        vehicles = 30
        weight = 0.5
        population = 80000
        headspace_gal = 18.0
        canister_g = { dist = "uniform", low = 60.0, high = 160.0 }
        """)
    path = tmp_path / "p.toml"
    path.write_text(scenario_text(groups, name="p", days=2))
    r = fleetsim.run(fleetsim.load_scenario(path), tmp_path / "o", figures=False)
    t, c = r.totals, r.comparison
    for name, pop in (("cars", 250000), ("trucks", 80000)):
        mine = t[t.group == name].set_index("day")
        theirs = c[c.group == name].set_index("day")
        np.testing.assert_allclose(mine.per_vehicle_tvv_kg, theirs.per_vehicle_tvv_g * pop / 1e3,
                                   rtol=1e-12)
        np.testing.assert_allclose(mine.aggregate_tvv_kg, theirs.aggregate_tvv_g * pop / 1e3,
                                   rtol=1e-12)
    whole = t[t.group == "(all)"].set_index("day")
    parts = t[t.group.isin(["cars", "trucks"])].groupby("day")
    np.testing.assert_allclose(whole.per_vehicle_tvv_kg, parts.per_vehicle_tvv_kg.sum(),
                               rtol=1e-12)
    assert (whole.population == 330000).all()


def test_fits_false_skips_the_fits_and_keeps_every_other_number(tmp_path):
    """Issue 22: [analysis] fits = false, for runs that need only the daily comparison."""
    from .test_moves_fleet import fleet_text

    text = fleet_text(n=1500, days=2, env='moves_zone = { state = "AZ", month = 7 }',
                      extra='[aggregate]\nconvention = "moves"\n')
    with_fits = fleetsim.run(parse_scenario(text), tmp_path / "a", figures=False)
    without = fleetsim.run(parse_scenario(text + "[analysis]\nfits = false\n"), tmp_path / "b",
                           figures=True)
    assert len(without.fits) == 0 and len(with_fits.fits) > 0
    assert not (without.path / "cumtvvcoeffs.csv").exists()
    assert not (without.path / "cumtvvcoeffs_moves.csv").exists()
    assert (with_fits.path / "cumtvvcoeffs_moves.csv").exists()
    a, b = with_fits.comparison, without.comparison
    assert b.aggregate_fit_tvv_g.isna().all() and a.aggregate_fit_tvv_g.notna().all()
    for col in ("per_vehicle_tvv_g", "aggregate_tvv_g", "aggregate_published_tvv_g",
                "aggregate_fleetsim_tvv_g", "moves_scaling_tvv_g"):
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)
    assert (without.path / "figures" / "tvg_tvv_curves.png").is_file()
    assert "fleetsim run" in summary_text(without.path)


# ------------------------------------------------------------------------------------------------
# The README's output blocks are what the commands print (apart from seconds)


def _readme_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```text\n(.*?)```", text, flags=re.S)


def _printed(path: Path, name: str) -> str:
    """What `fleetsim run` printed for a bundled run, as the README shows it: the run folder
    at outputs/NAME (read through a link of that name, so the lines wrap as the README's), the
    seconds as 0.0."""
    import tempfile

    with tempfile.TemporaryDirectory() as where:
        (Path(where) / "outputs").symlink_to(path.parent)
        cwd = os.getcwd()
        os.chdir(where)
        try:
            text = summary_text(Path("outputs") / name, seconds=0.0)
        finally:
            os.chdir(cwd)
    return text.strip() + "\n"


def _seconds_out(text: str) -> str:
    return re.sub(r"(engine \w+,)(\s)\d+(\.\d+)? s$", r"\1\g<2>0.0 s", text, flags=re.M)


def test_every_readme_output_block_is_what_the_commands_print(bundled_runs, tmp_path,
                                                              monkeypatch):
    """A block that starts with `fleetsim run NAME:` is that run's whole summary; a block of
    tables is found, line for line, in one run's summary; `$ fleetsim ...` blocks are run."""
    printed = {name: _printed(path, name) for name, path in bundled_runs.items()}
    blocks = _readme_blocks()
    assert len(blocks) >= 5
    for block in blocks:
        block = _seconds_out(block)
        first = block.splitlines()[0]
        if first.startswith("$ fleetsim "):
            monkeypatch.chdir(tmp_path)
            args = shlex.split(first[len("$ fleetsim "):])
            args = [str(ROOT / a) if (ROOT / a).is_file() else a for a in args]
            done = subprocess.run([sys.executable, "-m", "fleetsim.cli", *args], cwd=tmp_path,
                                  env={**os.environ, "PYTHONPATH": str(ROOT)},
                                  capture_output=True, text=True, check=True)
            assert done.stdout == block.split("\n", 1)[1], first
        elif m := re.match(r"fleetsim run ([\w-]+):", first):
            assert printed[m.group(1)] == block, m.group(1)
        else:
            assert any(block in text for text in printed.values()), block[:200]


def test_the_readme_fuel_shares_of_the_az_run_are_the_runs(bundled_runs):
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    m = re.search(r"([\d.]+) % of the cars are diesel and ([\d.]+) % electric, which vent "
                  r"nothing, and ([\d.]+) % E85", text)
    assert m, "the README's fuel-type sentence moved"
    vehicles = pd.read_parquet(bundled_runs["az-july-2020-cars"] / "vehicles.parquet")
    share = vehicles.groupby("fuel_type")["weight"].sum() / vehicles["weight"].sum() * 100
    assert [round(share[f], 2) for f in ("diesel", "electric", "e85")] == [
        float(v) for v in m.groups()]


def test_every_bundled_summary_fits_a_terminal_of_100_columns(bundled_runs):
    """`fleetsim show` (and what `fleetsim run` printed) at most 100 columns wide: tables
    wrapped with their labels repeated, prose wrapped; shown here with the README's paths."""
    for name, path in bundled_runs.items():
        text = _printed(path, name)
        widest = max(text.splitlines(), key=len)
        assert len(widest) <= 100, (name, widest)


def test_a_wrapped_table_repeats_its_labels_and_keeps_every_cell():
    from fleetsim.summary_text import fmt_table

    df = pd.DataFrame({"group": ["a", "b"], "day": [1, 2],
                       **{f"column number {i}": [float(i), i + 0.5] for i in range(8)}})
    text = fmt_table(df, width=60)
    parts = text.split("\n\n")
    assert len(parts) > 1
    for part in parts:
        lines = part.splitlines()
        assert lines[0].startswith("group  day") and max(map(len, lines)) <= 60
    cells = " ".join(parts)
    for i in range(8):
        assert f"column number {i}" in cells and f"{i + 0.5:.2f}" in cells


def test_the_comparisons_difference_columns_are_what_their_names_say(bundled_runs):
    """diff_g, rel_diff, fit_diff_g and fit_rel_diff against the subtraction and division
    their descriptions state (docs/outputs.md), written out here: a flipped sign fails."""
    for name, path in bundled_runs.items():
        c = pd.read_parquet(path / "comparison.parquet")
        pv, agg, fit = c.per_vehicle_tvv_g, c.aggregate_tvv_g, c.aggregate_fit_tvv_g
        np.testing.assert_allclose(c.diff_g, agg - pv, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(c.fit_diff_g, fit - pv, rtol=0, atol=1e-12, err_msg=name)
        some = pv.abs() > 1e-9
        # (differences of 1e-15 g are rounding: an absolute tolerance for those)
        np.testing.assert_allclose(c.rel_diff[some], ((agg - pv) / pv)[some], rtol=1e-9,
                                   atol=1e-12, err_msg=name)
        np.testing.assert_allclose(c.fit_rel_diff[some], ((fit - pv) / pv)[some], rtol=1e-9,
                                   atol=1e-12, err_msg=name)
        # e77-nonideal, day 3, tier2: the aggregate vents more than every vehicle (README)
        if name == "e77-nonideal":
            row = c[(c.group == "tier2") & (c.day == 3)].iloc[0]
            assert row.rel_diff > 0.2 and row.diff_g > 2.0


def test_the_readmes_az_numbers_are_the_runs(bundled_runs):
    """Issue 34: every number the README's prose quotes of the AZ run is the run's, computed
    here from its comparison table (the gap split as docs/conventions.md defines its steps)."""
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    text = text[text.index("On the same cars, MOVES' own method"):]  # the AZ run's paragraphs
    text = text[:text.index("`cumtvvcoeffs_moves.csv` in the run folder")]
    c = pd.read_parquet(bundled_runs["az-july-2020-cars"] / "comparison.parquet")
    fleet = c[c.group == "cars-2020"]
    pv, ap = fleet.per_vehicle_tvv_g.to_numpy(), fleet.aggregate_published_tvv_g.to_numpy()
    less = (1 - ap / pv) * 100
    by_year = c[c.group.str.contains("/MY")].groupby("group")[
        ["per_vehicle_tvv_g", "aggregate_published_tvv_g"]].mean()

    def quoted(pattern):
        m = re.search(pattern, text)
        assert m, pattern
        return [float(g) for g in m.groups()]

    assert quoted(r"gives (\d+)–(\d+) % less than simulating every vehicle") == [
        round(less.min()), round(less.max())]
    assert quoted(r"the same ([\d.]+) g on every day") == [round(float(ap[0]), 2)]
    assert np.ptp(ap) < 1e-12
    my20 = by_year.loc["cars-2020/MY2020"]
    assert quoted(r"MY2020: (\d+) % less, on ([\d.]+) g a day") == [
        round((1 - my20.aggregate_published_tvv_g / my20.per_vehicle_tvv_g) * 100),
        round(my20.per_vehicle_tvv_g, 2)]
    my81 = by_year.loc["cars-2020/MY1981"]
    assert quoted(r"MY1981: ([\d.]+) g a day less") == [
        round(my81.per_vehicle_tvv_g - my81.aggregate_published_tvv_g, 2)]
    total = fleet[["per_vehicle_tvv_g", "aggregate_tvv_g", "aggregate_fleetsim_tvv_g",
                   "leak_canister_tvv_g", "moves_algorithm_tvv_g", "moves_weights_tvv_g",
                   "moves_scaling_tvv_g"]].sum()
    leak = total.leak_canister_tvv_g
    averaging = total.aggregate_fleetsim_tvv_g - total.per_vehicle_tvv_g + leak
    assert quoted(r"The split of the ([\d.]+) g over the run") == [
        round(total.per_vehicle_tvv_g - total.aggregate_tvv_g, 2)]
    assert quoted(r"leakers vent ([\d.]+) g more") == [round(leak, 2)]
    assert quoted(r"averaging the vehicles into one adds ([\d.]+) g") == [round(averaging, 2)]
    assert quoted(r"tail\) takes ([\d.]+) g away") == [round(-total.moves_algorithm_tvv_g, 2)]
    assert quoted(r"capped at five days\) another ([\d.]+) g") == [
        round(-total.moves_weights_tvv_g, 2)]
    assert quoted(r"`average_vehicles.parquet`\) another ([\d.]+) g") == [
        round(-total.moves_scaling_tvv_g, 2)]
    assert quoted(r"every vehicle vents ([\d.]+)–([\d.]+) g a day") == [
        round(float(pv.min()), 2), round(float(pv.max()), 2)]
    assert quoted(r"Over the five days every vehicle vents ([\d.]+) g") == [
        round(total.per_vehicle_tvv_g, 2)]
    assert quoted(r"MOVES' curves ([\d.]+) g \(") == [round(float(ap.sum()), 2)]
    pressure = json.loads((bundled_runs["az-july-2020-cars"] / "manifest.json").read_text())
    assert quoted(r"Arizona's own County record, ([\d.]+) inHg") == [
        round(pressure["scenario"]["environment"]["pressure_inhg"], 3)]


def test_the_readmes_sample_week_numbers_are_the_runs(bundled_runs):
    """The same for the MOVES sample week's paragraph (moves-sample-week)."""
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    text = text[text.index("The share of cars that drove stays near MOVES'"):]
    text = text[:text.index("Trips purge canisters")]
    c = pd.read_parquet(bundled_runs["moves-sample-week"] / "comparison.parquet")
    g = c[c.group == "ld-2010"]
    pv, agg, ap = (g[f"{m}_tvv_g"].to_numpy() for m in ("per_vehicle", "aggregate",
                                                        "aggregate_published"))

    def quoted(pattern):
        m = re.search(pattern, text)
        assert m, pattern
        return [float(x) for x in m.groups()]

    # MOVES' share that drives: 1 − F of soak day 1 (samplevehiclesoakingday), which the
    # sampled days keep within sampling error every day.
    soaking = pd.read_csv(ROOT / "fleetsim" / "moves" / "data" / "samplevehiclesoakingday.csv")
    f1 = soaking[(soaking.soakDayID == 1) & (soaking.sourceTypeID == 21)].set_index("dayID").F
    assert quoted(r"MOVES' ([\d.]+) % every day") == [round((1 - f1[5]) * 100, 1)]
    assert quoted(r"within the sampling's ([\d.]+)–([\d.]+) %") == [
        round(g.drove_share.min() * 100, 1), round(g.drove_share.max() * 100, 1)]
    assert quoted(r"vents ([\d.]+)–([\d.]+) g a day from day 1") == [
        round(float(pv.min()), 2), round(float(pv.max()), 2)]
    above = (agg / pv - 1) * 100
    assert quoted(r"it lies (\d+)–(\d+) % above every vehicle") == [
        round(above.min()), round(above.max())]
    assert quoted(r"\(\+(\d+) % over the week, ([\d.]+) vs ([\d.]+) g per vehicle\)") == [
        round((agg.sum() / pv.sum() - 1) * 100), round(agg.sum(), 2), round(pv.sum(), 2)]
    total = g[["per_vehicle_tvv_g", "aggregate_fleetsim_tvv_g", "leak_canister_tvv_g",
               "moves_algorithm_tvv_g", "moves_weights_tvv_g"]].sum()
    averaging = total.aggregate_fleetsim_tvv_g - total.per_vehicle_tvv_g + total.leak_canister_tvv_g
    assert quoted(r"averaging the vehicles into one adds ([\d.]+) g") == [round(averaging, 2)]
    assert quoted(r"MOVES' algorithm takes ([\d.]+) g") == [round(-total.moves_algorithm_tvv_g, 2)]
    assert quoted(r"soak weights take ([\d.]+) g") == [round(-total.moves_weights_tvv_g, 2)]
    less = (1 - ap / pv) * 100
    assert quoted(r"on MOVES' weights gives ([\d.]+) g, (\d+)–(\d+) % less") == [
        round(float(ap.sum()), 2), round(less.min()), round(less.max())]
