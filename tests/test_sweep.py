"""Tier 3–4: sweeps locally and on Dask, their partitioned dataset, and bad sweep files."""

import os
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from fleetsim.cli import main
from fleetsim.sweep import run_sweep_file

from .conftest import SCENARIOS, scenario_text

SWEEP = SCENARIOS / "sweeps" / "rvp-temperature.toml"


def small_sweep(tmp_path, grid='"fuel.rvp_psi" = [7.0, 11.5]', extra=""):
    path = tmp_path / "s.toml"
    path.write_text(textwrap.dedent(f"""
        [sweep]
        name = "small"
        base = "{SCENARIOS / 'moves-ld-2010-5day.toml'}"
        [set]
        "groups[0].vehicles" = 300
        [grid]
        {grid}
        """) + extra)
    return path


def test_bundled_sweep_dataset_and_summary(tmp_path):
    r = run_sweep_file(SWEEP, out=tmp_path / "sw")
    daily = pd.read_parquet(tmp_path / "sw" / "daily")
    assert sorted(daily["point"].astype(int).unique()) == list(range(9))
    assert {"fuel__rvp_psi", "environment__diurnal__max_f", "per_vehicle_tvv_g"} <= set(
        daily.columns)
    s = r.summary
    assert len(s) == 9 and (s.vehicles == 2000).all()
    # TVV rises with RVP at every temperature, and with temperature at every RVP (Wade–Reddy
    # is monotone in both, and so is a canister's breakthrough).
    table = s.pivot(index="fuel__rvp_psi", columns="environment__diurnal__max_f", values="tvv_g")
    assert (table.diff(axis=0).iloc[1:] > 0).all().all()
    assert (table.diff(axis=1).iloc[:, 1:] > 0).all().all()
    assert (tmp_path / "sw" / "runs" / "point-008" / "vehicle_daily.parquet").is_file()


def test_sweep_on_dask_matches_local(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    path = small_sweep(tmp_path)
    local = run_sweep_file(path, out=tmp_path / "l")
    with distributed.LocalCluster(n_workers=1, processes=False,
                                  dashboard_address=":0") as cluster:
        remote = run_sweep_file(path, out=tmp_path / "d", engine="dask",
                                scheduler=cluster.scheduler_address)
    pd.testing.assert_frame_equal(local.summary, remote.summary, check_exact=True)


def test_each_point_is_a_dask_task_of_its_own(tmp_path):
    """Issue 35: on Dask the points are the tasks (one each, no chunk tasks: a point steps on
    its worker), each writes its own run folder, and the tables are the local sweep's."""
    distributed = pytest.importorskip("dask.distributed")
    path = small_sweep(tmp_path, '"fuel.rvp_psi" = [7.0, 9.0, 11.5]')
    local = run_sweep_file(path, out=tmp_path / "l", figures=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client, \
            distributed.get_task_stream(client) as stream:
        remote = run_sweep_file(path, out=tmp_path / "d", engine="dask", figures=False,
                                scheduler=cluster.scheduler_address)
    keys = [str(t["key"]) for t in stream.data]
    assert sorted(keys) == [f"fleetsim-small-point-{i:03d}-{os.getpid()}" for i in range(3)]
    pd.testing.assert_frame_equal(local.summary, remote.summary, check_exact=True)
    for i in range(3):
        for table in ("vehicles", "vehicle_daily", "fleet_hourly", "comparison"):
            pd.testing.assert_frame_equal(
                pd.read_parquet(tmp_path / "l" / "runs" / f"point-{i:03d}" / f"{table}.parquet"),
                pd.read_parquet(tmp_path / "d" / "runs" / f"point-{i:03d}" / f"{table}.parquet"),
                check_exact=True)


@pytest.mark.parametrize("grid, message", [
    ('"fuel.rvpp_psi" = [7.0]', "fuel.rvpp_psi: unknown key (did you mean 'rvp_psi'?)"),
    ('"fuel.rvp_psi" = [30.0]', "fuel.rvp_psi: must be a finite number in [4, 16], got 30"),
    ('"groups[3].vehicles" = [5]', "'groups[3].vehicles': the base has 1 group (indices"),
    ('"fuel.rvp_psi" = []', "must be a non-empty list"),
])
def test_bad_sweep_gets_one_line(tmp_path, capsys, grid, message):
    path = small_sweep(tmp_path, grid)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_cli_sweep_prints_summary(tmp_path, capsys):
    assert main(["sweep", str(small_sweep(tmp_path)), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "fuel__rvp_psi" in out and "Wrote" in out


@pytest.mark.parametrize("grid, n", [('"fuel.rvp_psi" = [%s]\n"groups[0].vehicles" = [%s]', 10**6),
                                     ('"fuel.rvp_psi" = [%s]', 1001)])
def test_a_sweep_over_the_cap_is_refused_at_once(tmp_path, capsys, grid, n):
    base = tmp_path / "base.toml"
    base.write_text(scenario_text(name="base"))
    if n == 1001:
        body = grid % ", ".join(f"{4 + 12 * i / 1000:.4f}" for i in range(1001))
    else:
        body = grid % (", ".join(["9.0"] * 1000), ", ".join(str(i + 1) for i in range(1000)))
    sweep = tmp_path / "big.toml"
    sweep.write_text(f'[sweep]\nname = "big"\nbase = "base.toml"\n[grid]\n{body}\n')
    for args in (["validate", str(sweep)], ["sweep", str(sweep), "--out", str(tmp_path / "o")]):
        assert main(args) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"{n:,} points" in err and "at most 1,000" in err
    assert not (tmp_path / "o").exists()


def test_sweep_on_a_local_dask_cluster_of_two_workers_gives_the_local_tables(tmp_path, capsys):
    """`fleetsim sweep … --engine dask --workers 2` (no --scheduler) runs, and gives the local
    sweep's tables exactly; every point has its figures, and the sweep its own."""
    pytest.importorskip("dask.distributed")
    path = small_sweep(tmp_path)
    assert main(["sweep", str(path), "--out", str(tmp_path / "l")]) == 0
    assert main(["sweep", str(path), "--out", str(tmp_path / "d"), "--engine", "dask",
                 "--workers", "2"]) == 0
    capsys.readouterr()
    for name in ("summary.parquet", "daily"):
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "l" / name),
                                      pd.read_parquet(tmp_path / "d" / name), check_exact=True)
    for folder in (tmp_path / "l", tmp_path / "d"):
        assert (folder / "figures" / "sweep.png").is_file()
        for point in (folder / "runs").iterdir():
            assert (point / "figures" / "daily_tvv_by_method.png").is_file(), point


def test_a_sweep_of_moves_fleets_prints_a_row_per_point():
    """Issue 22: the sweep's table fits a screen: a MOVES fleet's 41 model years per point stay
    in summary.parquet, the table shows the fleet's TVV by method, a row a point."""
    from fleetsim.sweep import SweepResult

    summary = pd.DataFrame({"point": [0] * 41 + [1] * 41,
                            "group": [f"cars/MY{1980 + k}" for k in range(41)] * 2,
                            "tvv_g": 1.0})
    fleet = pd.DataFrame({"per_vehicle_tvv_g": [7.4, 1.0], "aggregate_tvv_g": [5.8, 0.8],
                          "aggregate_fit_tvv_g": [float("nan")] * 2,
                          "aggregate_published_tvv_g": [5.7, 0.7], "point": [0, 1],
                          "environment__moves_zone__state": ["AZ", "AK"]})
    text = SweepResult(Path("out"), summary, fleet).describe()
    lines = text.splitlines()
    assert len(lines) == 1 + 1 + 2 + 2  # title, header, two points, blank, "Wrote"
    assert "per-vehicle" in lines[1] and "aggregate-published" in lines[1]
    assert "aggregate-fit" not in lines[1]  # no fits in this sweep: the column is dropped
    assert "MY19" not in text


def test_the_rows_that_stand_for_the_whole_fleet():
    """fleet_row_names, the summary's and the sweep's one rule, case by case as its docstring
    states it."""
    from fleetsim.summary_text import fleet_row_names

    all_rows = {"(all)", "cars", "MY2019", "MY2020", "trucks", "pickups"}
    # One MOVES fleet every group came from: the fleet itself (its rows are the whole fleet).
    assert fleet_row_names(all_rows, [("MY2019", "cars"), ("MY2020", "cars")]) == ["cars"]
    # A MOVES fleet and a group of the user's own: the whole fleet is (all).
    assert fleet_row_names(all_rows, [("MY2019", "cars"), ("pickups", None)]) == ["(all)"]
    # Two MOVES fleets: (all).
    assert fleet_row_names(all_rows, [("MY2019", "cars"), ("MY2020", "trucks")]) == ["(all)"]
    # One group of the user's: that group (a run of one group has no (all) rows).
    assert fleet_row_names({"pickups"}, [("pickups", None)]) == ["pickups"]
    # Several plain groups: (all).
    assert fleet_row_names(all_rows, [("pickups", None), ("trucks", None)]) == ["(all)"]
    # No (all) rows and several MOVES fleets (a table without them): the fleets.
    assert fleet_row_names({"cars", "trucks"}, [("a", "cars"), ("b", "trucks")]) == ["cars",
                                                                                     "trucks"]


def test_the_tau_numbers_docs_conventions_quotes_are_the_bundled_sweeps(tmp_path):
    """docs/conventions.md quotes the purge-time-constant sweep: run it and read them back."""
    import re

    from .conftest import ROOT

    text = " ".join((ROOT / "docs" / "conventions.md").read_text(encoding="utf-8").split())
    m = re.search(r"the week's TVV per vehicle is ([\d., and]+) g for τ = ([\d, and]+) min, "
                  r"while the aggregate \(MOVES' convention\) stays at ([\d.]+) g .*?the "
                  r"aggregate lies ([\d.]+) g above every vehicle at τ = 5 min and ([\d.]+) g "
                  r"below it at 80 min", text)
    assert m, "the τ sentence of docs/conventions.md moved"
    quoted = [float(v) for v in re.findall(r"\d+\.\d+", m.group(1))]
    taus = [float(v) for v in re.findall(r"\d+", m.group(2))]
    r = run_sweep_file(SCENARIOS / "sweeps" / "purge-time-constant.toml", out=tmp_path / "tau",
                       figures=False)
    rows = r.summary.sort_values("activity__purge_time_constant_min")
    assert rows["activity__purge_time_constant_min"].tolist() == taus
    assert [round(v, 2) for v in rows["tvv_g"]] == quoted
    assert set(rows["aggregate_tvv_g"].round(2)) == {float(m.group(3))}
    gap = (rows["aggregate_tvv_g"] - rows["tvv_g"]).round(2).tolist()
    assert [gap[0], gap[-1]] == [float(m.group(4)), -float(m.group(5))]


def test_sweep_tables_carry_units_and_every_method(tmp_path):
    """outputs.md's promise for the sweep folder: units and descriptions on every column, the
    version and table name on every file, and every method in summary.parquet (MOVES' own,
    aggregate-published, included), so the printed table can be rebuilt from it."""
    import pyarrow.parquet as pq

    r = run_sweep_file(small_sweep(tmp_path), out=tmp_path / "sw", figures=False)
    files = [tmp_path / "sw" / "summary.parquet",
             *sorted((tmp_path / "sw" / "daily").glob("point=*/part-0.parquet"))]
    assert len(files) == 3
    for path in files:
        schema = pq.read_schema(path)
        assert schema.metadata[b"fleetsim_version"] and schema.metadata[b"table"] in (
            b"sweep_summary", b"sweep_daily")
        for field in schema:
            assert field.metadata[b"unit"] and field.metadata[b"description"], (path, field)
    summary = pq.read_schema(files[0])
    assert summary.field("fuel__rvp_psi").metadata[b"unit"] == b"psi"
    for method in ("aggregate_tvv_g", "aggregate_fit_tvv_g", "aggregate_published_tvv_g"):
        assert method in summary.names
    printed = r.describe().splitlines()[0].split()
    assert set(printed) <= set(summary.names)
    stored = pd.read_parquet(files[0])
    published = stored["aggregate_published_tvv_g"].to_numpy()
    comparison = pd.read_parquet(tmp_path / "sw" / "runs" / "point-000" / "comparison.parquet")
    own = comparison[comparison.group == stored.group[0]]["aggregate_published_tvv_g"].sum()
    assert published[0] == pytest.approx(own, rel=1e-12)


def test_the_national_benchmark_is_every_state_zone_in_every_month():
    """Issue 35: 636 points, MOVES' 53 state zones × 12 months, 2,000 cars each, fits off."""
    from fleetsim.sweep import load_sweep
    from fleetsim.sweep_plot import TILES

    _, _, points, fixed, _, _ = load_sweep(SCENARIOS / "sweeps" / "national-2020.toml")
    assert len(points) == 636
    assert {p["environment.moves_zone.state"] for p in points} == set(TILES)
    assert {p["environment.moves_zone.month"] for p in points} == set(range(1, 13))
    assert fixed["groups[0].vehicles"] == 2000 and fixed["analysis.fits"] is False


def test_a_point_that_asks_for_dask_steps_on_its_worker(tmp_path):
    """A sweep of scenarios whose own engine is Dask, run as Dask tasks: each point steps with
    the vectorized stepper on its worker (no cluster inside a task), the local tables."""
    distributed = pytest.importorskip("dask.distributed")
    path = small_sweep(tmp_path)
    path.write_text(path.read_text().replace(
        '"groups[0].vehicles" = 300', '"groups[0].vehicles" = 300\n"scenario.engine" = "dask"'))
    local = run_sweep_file(path, out=tmp_path / "l", figures=False, engine="vectorized")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as cluster:
        remote = run_sweep_file(path, out=tmp_path / "d", figures=False, engine="dask",
                                scheduler=cluster.scheduler_address)
    pd.testing.assert_frame_equal(local.summary, remote.summary, check_exact=True)
