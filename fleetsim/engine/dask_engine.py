"""``--engine dask``: the fleet's chunks as tasks on ``dask.distributed``.

Each task builds its chunk of vehicles (from the seed and the vehicle indices, so a worker needs
no data but the plan), runs the vectorized stepper, writes its own Parquet parts under the run's
folder and returns only the chunk's block sums and traces. A part is written atomically under a
name fixed by the chunk, so a retried task replaces its part instead of adding rows. The client
adds the summaries in vehicle order: the numbers are the local engine's, byte for byte.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from fleetsim import activity
from fleetsim.engine.summary import ChunkSummary, summarize
from fleetsim.engine.timeline import Timeline
from fleetsim.errors import FleetsimInputError
from fleetsim.fleet import FleetPlan
from fleetsim.io.writer import write_part

TASK_RETRIES = 2


def part_name(gi: int, start: int) -> str:
    return f"part-g{gi:03d}-v{start:012d}"


def simulate_part(plan: FleetPlan, timeline: Timeline, gi: int, start: int, stop: int,
                  folder: str) -> ChunkSummary:
    """One task: simulate vehicles ``start..stop`` of group ``gi`` and write their parts."""
    from fleetsim.runner import chunk_tables, step_chunk

    s = plan.scenario
    chunk = plan.build(gi, start, stop)
    events = activity.chunk_events(s, plan.trip_table, chunk, timeline)  # its own trips
    res = step_chunk(s, chunk, timeline, "vectorized", events=events)
    vehicles, daily = chunk_tables(chunk, res, timeline.n_days, events, activity.describe(s),
                                   s.groups[gi].moves)
    name = part_name(gi, start)
    write_part(Path(folder), "vehicles", name, vehicles, s.sha256)
    write_part(Path(folder), "vehicle_daily", name, daily, s.sha256)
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


def run_chunks_on_dask(plan: FleetPlan, timeline: Timeline, chunk_size: int, folder: Path, *,
                       workers: int | None = None, scheduler: str | None = None):
    """Yield each chunk's :class:`ChunkSummary` as its task finishes (any order)."""
    from dask.distributed import as_completed

    with client_for(workers, scheduler) as client:
        shared_plan, shared_timeline = client.scatter([plan, timeline], broadcast=True)
        futures = [client.submit(simulate_part, shared_plan, shared_timeline, gi, start, stop,
                                 str(folder), key=f"fleetsim-{plan.scenario.sha256[:12]}-"
                                 f"{part_name(gi, start)}", retries=TASK_RETRIES, pure=False)
                   for gi, start, stop in plan.chunks(chunk_size)]
        for future in as_completed(futures):
            yield future.result()
