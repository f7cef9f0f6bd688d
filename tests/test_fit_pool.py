"""The fits on a worker process (fleetsim.concurrency, a ProcessPoolExecutor of one forked
worker): the same bytes as fitting in the run's own process, errors raised where the fit is
read, what the worker has not started fitted here, and an abandoned run leaves no worker."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pandas as pd
import pytest

import fleetsim
import fleetsim.analysis.report
from fleetsim import concurrency
from fleetsim.analysis.fit import fit_hyperbola
from fleetsim.scenario import parse_scenario

from .conftest import SCENARIOS

needs_fork = pytest.mark.skipif(not concurrency.may_fork(),
                                reason="workers fork only on Linux, with no other thread")


def _arguments(k: int) -> dict:
    x = np.linspace(0.0, 400.0 + 10 * k, 101)
    y = np.maximum(0.0, x[:, None] - np.array([60.0, 90.0 + k, 150.0])[None, :]).mean(axis=1)
    return {"tvg_g": x, "tvv_g": y, "slope_one": bool(k % 2), "name": f"f{k}"}


def _same(a, b) -> None:
    assert a.hyperbola.coefficients == b.hyperbola.coefficients
    # (NaN where a score has no path: assert_equal takes NaN for NaN)
    np.testing.assert_equal(dataclasses.astuple(a.score), dataclasses.astuple(b.score))
    assert a.status == b.status


@needs_fork
def test_the_worker_and_this_process_give_the_same_fits():
    """Fits answered by the worker, and those this process takes back while it waits (not yet
    started by the worker), equal fit_hyperbola called here."""
    pool = concurrency.Workers(1)
    try:
        futures = {f"f{k}": pool.submit(fit_hyperbola, **_arguments(k)) for k in range(8)}
        got = pool.results(futures, fit_hyperbola,
                           {f"f{k}": ((), _arguments(k)) for k in range(8)})
    finally:
        pool.close()
    for k in range(8):
        _same(got[f"f{k}"], fit_hyperbola(**_arguments(k)))
    assert all(p.exitcode == 0 for p in pool.processes)


@needs_fork
def test_a_fit_that_fails_in_the_worker_raises_where_it_is_read():
    pool = concurrency.Workers(1)
    try:
        bad = pool.submit(fit_hyperbola, tvg_g=[0.0, 1.0], tvv_g=[0.0, 0.0])
        good = pool.submit(fit_hyperbola, **_arguments(0))
        with pytest.raises(ValueError, match="need at least 6 points"):
            pool.results({"bad": bad})
        assert pool.results({"good": good})["good"].status == "ok"
    finally:
        pool.close()


@needs_fork
def test_a_worker_that_dies_loses_no_fit():
    """The worker killed from outside with fits queued: every fit is still answered, here, and
    equals fitting here."""
    pool = concurrency.Workers(1)
    try:
        futures = {f"f{k}": pool.submit(fit_hyperbola, **_arguments(k)) for k in range(12)}
        for process in pool.processes:
            process.kill()
        got = pool.results(futures, fit_hyperbola,
                           {f"f{k}": ((), _arguments(k)) for k in range(12)})
    finally:
        pool.kill()
    for k in range(12):
        _same(got[f"f{k}"], fit_hyperbola(**_arguments(k)))


@needs_fork
def test_kill_stops_the_worker_with_fits_unanswered():
    pool = concurrency.Workers(1)
    for k in range(40):
        pool.submit(fit_hyperbola, **_arguments(k))
    pool.kill()
    assert pool.processes and not any(p.is_alive() for p in pool.processes)


def test_no_fork_while_another_thread_runs():
    """A thread besides the caller's may hold a lock mid-way, which a fork would copy held:
    then the fits are computed here."""
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert not concurrency.may_fork()
        assert isinstance(concurrency.fit_workers(100, 16), concurrency.Inline)
    finally:
        release.set()
        other.join()


def test_few_fits_are_computed_here():
    assert isinstance(concurrency.fit_workers(3, 16), concurrency.Inline)


@needs_fork
def test_a_run_fits_the_same_on_the_worker_as_here(monkeypatch, tmp_path):
    """mixed-cars-pickups' tables with the fits on the worker and all in this process: the
    same bytes."""
    text = (SCENARIOS / "mixed-cars-pickups.toml").read_text()
    scenario = parse_scenario(text, SCENARIOS)
    out, chosen, real = {}, [], concurrency.fit_workers

    def recorded(n_fits, least):
        chosen.append(type(pool := real(n_fits, least)).__name__)
        return pool

    monkeypatch.setattr(fleetsim.analysis.report, "fit_workers", recorded)
    for where, least in (("worker", 0), ("here", 10**9)):
        monkeypatch.setattr(fleetsim.analysis.report, "POOL_MIN_FITS", least)
        fleetsim.run(scenario, out_dir=tmp_path / where, figures=False)
        out[where] = {name: pd.read_parquet(tmp_path / where / f"{name}.parquet")
                      for name in ("fits", "fleet_hourly", "comparison", "curves")}
    assert chosen == ["Workers", "Inline"]
    for name, table in out["worker"].items():
        pd.testing.assert_frame_equal(table, out["here"][name], check_exact=True)
    assert (out["worker"]["fits"].status == "ok").any()


@needs_fork
def test_the_run_starts_its_fit_worker_before_stepping_and_stops_it_if_the_run_fails(
        monkeypatch, tmp_path):
    """The run forks the fit worker when it starts (so the worker is ready while the fleet
    steps); a run that fails while stepping stops it and leaves no folder."""
    import fleetsim.runner

    started = []

    def recorded(n_fits, least):
        started.append(pool := concurrency.Workers(1))
        return pool

    def fails(*_):
        assert started and all(p.is_alive() for p in started[0].processes)  # already running
        raise RuntimeError("stepping failed")

    monkeypatch.setattr(fleetsim.analysis.report, "fit_workers", recorded)
    monkeypatch.setattr(fleetsim.runner, "_simulate", fails)
    scenario = parse_scenario((SCENARIOS / "mixed-cars-pickups.toml").read_text(), SCENARIOS)
    with pytest.raises(RuntimeError, match="stepping failed"):
        fleetsim.run(scenario, out_dir=tmp_path / "run", figures=False)
    assert not any(p.is_alive() for p in started[0].processes)
    assert not (tmp_path / "run").exists()
