"""Shared helpers for the test-suite: small scenarios written on the fly."""

from __future__ import annotations

import os
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import settings

# No Hypothesis deadlines: speed goals live in benchmarks/, never in timed tests, and a noisy
# shared machine (or a kernel's first, compiling call) would fail them by chance. CI runs a
# fixed set of examples (``derandomize``; .ci/run sets HYPOTHESIS_PROFILE=ci) so that a red CI
# can be reproduced; ``make test`` draws new examples every run.
settings.register_profile("fleetsim", deadline=None)
settings.register_profile("ci", settings.get_profile("fleetsim"), derandomize=True,
                          print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fleetsim"))

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
#: The MOVES tables the package ships (what a user's machine has): the tests read these, so a bare
#: clone passes. ``SHARED_MOVES`` is the project's source copy beside the clone, where it exists;
#: tests/test_bundled_tables.py checks that the shipped tables equal it.
MOVES_DIR = ROOT / "fleetsim" / "moves" / "data"
SHARED_MOVES = ROOT.parent / "shared" / "moves"


def scenario_text(groups: str = "", *, name: str = "t", days: int = 3, extra: str = "",
                  environment: str = 'diurnal = { min_f = 65.0, max_f = 105.0, shape = "sine" }',
                  fuel: str = "rvp_psi = 10.0", canister: str = "backpurge_fraction = 0.35",
                  engine: str = "vectorized", events: str = "") -> str:
    groups = groups or textwrap.dedent("""
        [[groups]]
        name = "g"
        vehicles = 1
        headspace_gal = 10.5
        canister_g = 80.0
        """)
    return textwrap.dedent(f"""
        [scenario]
        name = "{name}"
        seed = 7
        engine = "{engine}"
        days = {days}

        [environment]
        {environment}

        [fuel]
        {fuel}

        [canister]
        {canister}
        """) + events + groups + extra


def park_drive_park(first_h: int, purge_fraction: float, second_h: int,
                    drive_h: int = 0) -> str:
    """[[events]] TOML: a park, a drive, a park."""
    return textwrap.dedent(f"""
        [[events]]
        type = "park"
        hours = {first_h}
        [[events]]
        type = "drive"
        purge_fraction = {purge_fraction}
        hours = {drive_h}
        [[events]]
        type = "park"
        hours = {second_h}
        """)


@pytest.fixture
def write_scenario(tmp_path):
    def _write(text: str, file_name: str = "s.toml") -> Path:
        path = tmp_path / file_name
        path.write_text(text)
        return path

    return _write


@pytest.fixture(autouse=True)
def _no_dask_offload_thread():
    """Leave no thread of Dask's behind a test.

    distributed keeps an idle "Dask-Offload" thread for the life of the process once a client
    has used it. fleetsim rightly refuses to fork its fit and figure workers while a thread it
    did not start is alive (fleetsim.concurrency.may_fork), so every test after a Dask test
    would run those workers' in-process fallback instead of the workers. Each test starts
    without it: the pool is shut down and replaced by a fresh one, whose thread starts only
    when Dask next offloads (distributed looks the pool up at each call).
    """
    yield
    utils = sys.modules.get("distributed.utils")
    pool = getattr(utils, "_offload_executor", None)
    if pool is not None and getattr(pool, "_threads", None):
        pool.shutdown(wait=True)
        utils._offload_executor = type(pool)(max_workers=1, thread_name_prefix="Dask-Offload")
