"""The fits on a second process (fleetsim.analysis.fit_pool): the same bytes as fitting in the
run's own process, errors raised where the fit is read, and an abandoned run leaves no child."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import threading

import numpy as np
import pandas as pd
import pytest

import fleetsim
import fleetsim.analysis.report
from fleetsim.analysis import fit_pool
from fleetsim.analysis.fit import fit_hyperbola
from fleetsim.scenario import parse_scenario

from .conftest import SCENARIOS


def _arguments(k: int) -> dict:
    x = np.linspace(0.0, 400.0 + 10 * k, 101)
    y = np.maximum(0.0, x[:, None] - np.array([60.0, 90.0 + k, 150.0])[None, :]).mean(axis=1)
    return {"tvg_g": x, "tvv_g": y, "slope_one": bool(k % 2), "name": f"f{k}"}


@pytest.fixture(params=[True, False], ids=["forked", "fresh"])
def fork(request) -> bool:
    """The child as a fork of this process, and as a fresh interpreter."""
    return request.param


def test_the_child_and_this_process_give_the_same_fits(fork):
    """Fits answered by the child, and those this process takes over while it waits, equal
    fit_hyperbola called here, coefficient for coefficient and score for score."""
    pool = fit_pool.FitPool(fork)
    assert isinstance(pool.proc, fit_pool.ForkedChild) == fork
    try:
        futures = {f"f{k}": pool.submit(**_arguments(k)) for k in range(8)}
        got = pool.results(futures)
    finally:
        pool.close()
    for k in range(8):
        here = fit_hyperbola(**_arguments(k))
        assert got[f"f{k}"].hyperbola.coefficients == here.hyperbola.coefficients
        # (NaN where a score has no path: assert_equal takes NaN for NaN)
        np.testing.assert_equal(dataclasses.astuple(got[f"f{k}"].score),
                                dataclasses.astuple(here.score))
        assert got[f"f{k}"].status == here.status
    assert pool.proc.returncode == 0


def test_a_fit_that_fails_in_the_child_raises_where_it_is_read(fork):
    pool = fit_pool.FitPool(fork)
    try:
        bad = pool.submit(tvg_g=[0.0, 1.0], tvv_g=[0.0, 0.0])
        good = pool.submit(**_arguments(0))
        with pytest.raises(ValueError, match="need at least 6 points"):
            pool.results({"bad": bad})
        assert pool.results({"good": good})["good"].status == "ok"
    finally:
        pool.close()


def test_a_child_that_dies_loses_no_fit(fork):
    """The child killed from outside with fits queued and sent: every fit is still answered,
    here, and equals fitting here."""
    pool = fit_pool.FitPool(fork)
    try:
        futures = {f"f{k}": pool.submit(**_arguments(k)) for k in range(12)}
        pool.proc.kill()
        got = pool.results(futures)
    finally:
        pool.close()
    assert pool.dead
    for k in range(12):
        assert got[f"f{k}"].hyperbola.coefficients == fit_hyperbola(
            **_arguments(k)).hyperbola.coefficients


def test_kill_stops_the_child_with_fits_unanswered(fork):
    pool = fit_pool.FitPool(fork)
    for k in range(40):
        pool.submit(**_arguments(k))
    pool.kill()
    assert pool.proc.poll() is not None
    assert not any(t.is_alive() for t in pool.threads)


@pytest.mark.skipif(not fit_pool.may_fork(), reason="forks only on Linux, with one thread")
def test_a_forked_child_keeps_none_of_this_process_files():
    """A pipe this process opened before the fork closes for its reader when this process
    closes its end: the child holds no copy (were it to, the figure process would not see its
    input close while the fits are served)."""
    import select

    read_end, write_end = os.pipe()
    pool = fit_pool.FitPool(fork=True)
    try:
        os.close(write_end)
        ready, _, _ = select.select([read_end], [], [], 10.0)
        assert ready and os.read(read_end, 1) == b""  # end of file, not a wait
        assert pool.results({"a": pool.submit(**_arguments(0))})["a"].status == "ok"
    except BaseException:
        pool.kill()  # a child holding its own input's copy would never see it close
        raise
    finally:
        os.close(read_end)
    pool.close()
    assert pool.proc.returncode == 0


def test_no_fork_while_another_thread_runs():
    """A thread besides the caller's may hold a lock mid-way, which a fork would copy held:
    then the child is a fresh interpreter."""
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert not fit_pool.may_fork()
        pool = fit_pool.FitPool()
        assert isinstance(pool.proc, subprocess.Popen)
        pool.close()
    finally:
        release.set()
        other.join()


def test_a_run_fits_the_same_on_the_child_as_here(monkeypatch, tmp_path, fork):
    """mixed-cars-pickups' fits (every file but the manifest) with the fits on the child and
    all in this process: the same bytes."""
    monkeypatch.setattr(fit_pool, "may_fork", lambda: fork)
    text = (SCENARIOS / "mixed-cars-pickups.toml").read_text()
    scenario = parse_scenario(text, SCENARIOS)
    out, chosen, real = {}, [], fit_pool.fit_pool

    def recorded(n_fits):
        chosen.append(type(pool := real(n_fits)).__name__)
        return pool

    monkeypatch.setattr(fleetsim.analysis.report, "fit_pool", recorded)
    for where, least in (("child", 0), ("here", 10**9)):
        monkeypatch.setattr(fit_pool, "POOL_MIN_FITS", least)
        fleetsim.run(scenario, out_dir=tmp_path / where, figures=False)
        out[where] = {name: pd.read_parquet(tmp_path / where / f"{name}.parquet")
                      for name in ("fits", "fleet_hourly", "comparison", "curves")}
    assert chosen == ["FitPool", "InlineFits"]
    for name, table in out["child"].items():
        pd.testing.assert_frame_equal(table, out["here"][name], check_exact=True)
    assert (out["child"]["fits"].status == "ok").any()


def test_the_run_starts_its_fit_process_before_stepping_and_stops_it_if_the_run_fails(
        monkeypatch, tmp_path):
    """The run starts the fit child when it starts (so it imports while the fleet steps); a
    run that fails while stepping stops it and leaves no folder."""
    import fleetsim.runner

    started = []

    def recorded(n_fits):
        started.append(pool := fit_pool.FitPool())
        return pool

    def fails(*_):
        assert started and started[0].proc.poll() is None  # already running
        raise RuntimeError("stepping failed")

    monkeypatch.setattr(fleetsim.analysis.report, "fit_pool", recorded)
    monkeypatch.setattr(fleetsim.runner, "_simulate", fails)
    scenario = parse_scenario((SCENARIOS / "mixed-cars-pickups.toml").read_text(), SCENARIOS)
    with pytest.raises(RuntimeError, match="stepping failed"):
        fleetsim.run(scenario, out_dir=tmp_path / "run", figures=False)
    assert started[0].proc.poll() is not None
    assert not (tmp_path / "run").exists()
