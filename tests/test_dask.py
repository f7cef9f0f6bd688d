"""Tier 3: ``--engine dask`` on a local cluster gives the local engine's results."""

import numpy as np
import pandas as pd
import pytest

import fleetsim
from fleetsim.io import rows

from .conftest import SCENARIOS

distributed = pytest.importorskip("dask.distributed")

TABLES = ("vehicles", "vehicle_daily", "fleet_hourly", "curves", "fits", "comparison")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as c:
        yield c


def _same(local, other):
    for name in TABLES:
        a, b = local.table(name), other.table(name)
        pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_dask_matches_local_engine_exactly(tmp_path, cluster):
    path = SCENARIOS / "moves-ld-2010-5day.toml"
    local = fleetsim.run(path, tmp_path / "local", figures=False)
    on_dask = fleetsim.run(path, tmp_path / "dask", figures=False, engine="dask",
                           chunk_size=4096, scheduler=cluster.scheduler_address)
    assert len(list((tmp_path / "dask" / "vehicle_daily").glob("*.parquet"))) == 5
    _same(local, on_dask)


def test_failed_task_is_retried_without_duplicate_rows(tmp_path, cluster, monkeypatch):
    real = rows.write_part
    failed = set()

    def flaky(folder, table, name, data, sha):
        # The first attempt at one chunk dies after writing its vehicles part.
        out = real(folder, table, name, data, sha)
        if table == "vehicles" and name.endswith("v000000004096") and name not in failed:
            failed.add(name)
            raise OSError("worker lost")
        return out

    monkeypatch.setattr(rows, "write_part", flaky)
    path = SCENARIOS / "moves-ld-2010-5day.toml"
    local = fleetsim.run(path, tmp_path / "local", figures=False)
    on_dask = fleetsim.run(path, tmp_path / "dask", figures=False, engine="dask",
                           chunk_size=4096, scheduler=cluster.scheduler_address)
    assert failed  # the failure did happen
    vehicles = on_dask.vehicles
    assert vehicles.vehicle_id.is_unique and len(vehicles) == 20_000
    _same(local, on_dask)


def test_dask_engine_starts_its_own_local_cluster(tmp_path):
    r = fleetsim.run(SCENARIOS / "e77-ideal.toml", tmp_path / "d", figures=False,
                     engine="dask", workers=1)
    local = fleetsim.run(SCENARIOS / "e77-ideal.toml", tmp_path / "l", figures=False)
    np.testing.assert_array_equal(r.comparison.per_vehicle_tvv_g,
                                  local.comparison.per_vehicle_tvv_g)


def test_dask_partitions_carry_their_own_trips(tmp_path, cluster):
    """Per-vehicle activity on Dask: each task draws its vehicles' days from the seed and
    their indices, so the results are the local engine's exactly."""
    text = (SCENARIOS / "moves-sample-week.toml").read_text().replace("vehicles = 20000",
                                                                    "vehicles = 9000")
    path = tmp_path / "week.toml"
    path.write_text(text)
    scenario = fleetsim.load_scenario(path)
    local = fleetsim.run(scenario, tmp_path / "local", figures=False)
    on_dask = fleetsim.run(scenario, tmp_path / "dask", figures=False, engine="dask",
                           chunk_size=4096, scheduler=cluster.scheduler_address)
    _same(local, on_dask)
    assert on_dask.vehicle_daily.trips.sum() > 0
