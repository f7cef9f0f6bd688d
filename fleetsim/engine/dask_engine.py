"""``--engine dask``: the fleet's chunks as tasks on ``dask.distributed``.

Each task builds its chunk of vehicles (from the seed and the vehicle indices, so a worker needs
no data but the plan), runs the vectorized stepper, writes its own Parquet parts under the run's
folder and returns only the chunk's block sums and traces. A part is written atomically under a
name fixed by the chunk, so a retried task replaces its part instead of adding rows. The client
adds the summaries in vehicle order: the numbers are the local engine's, byte for byte.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager

from fleetsim.engine.chunks import build_chunk, step_chunk
from fleetsim.engine.summary import ChunkSummary, summarize
from fleetsim.engine.timeline import Timeline
from fleetsim.errors import FleetsimInputError
from fleetsim.fleet import FleetPlan

TASK_RETRIES = 2


def simulate_part(plan: FleetPlan, timeline: Timeline, gi: int, start: int, stop: int,
                  write: Callable) -> ChunkSummary:
    """One task: simulate vehicles ``start..stop`` of group ``gi`` and write their parts with
    ``write(gi, start, chunk, result, events)`` (picklable; the runner gives it)."""
    chunk, events = build_chunk(plan, timeline, gi, start, stop)
    res = step_chunk(plan.scenario, chunk, timeline, "vectorized", events=events)
    write(gi, start, chunk, res, events)
    return summarize(chunk, res, events)


@contextmanager
def client_for(workers: int | None, scheduler: str | None):
    """A client of an existing scheduler, or of a local cluster started (and stopped) here."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise FleetsimInputError("--engine: 'dask' needs dask.distributed; install "
                                 "fleetsim[dask]") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise FleetsimInputError(f"--scheduler: cannot reach {scheduler}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    with LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        yield client


def run_chunks_on_dask(plan: FleetPlan, timeline: Timeline, chunk_size: int, write: Callable,
                       *, workers: int | None = None, scheduler: str | None = None):
    """Yield each chunk's :class:`ChunkSummary` as its task finishes (any order); each task
    writes its own parts with ``write`` (see :func:`simulate_part`)."""
    from dask.distributed import as_completed

    with client_for(workers, scheduler) as client:
        shared_plan, shared_timeline = client.scatter([plan, timeline], broadcast=True)
        futures = [client.submit(simulate_part, shared_plan, shared_timeline, gi, start, stop,
                                 write, key=f"fleetsim-{plan.scenario.sha256[:12]}-"
                                 f"g{gi:03d}-v{start:012d}", retries=TASK_RETRIES, pure=False)
                   for gi, start, stop in plan.chunks(chunk_size)]
        for future in as_completed(futures):
            yield future.result()
