"""Chunk stepping, the one path the local run and the Dask tasks share: build a chunk of
vehicles and its activity, and step it through the chosen stepper."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from fleetsim import activity
from fleetsim.activity import StepEvents
from fleetsim.config import Scenario
from fleetsim.engine import agents, vectorized
from fleetsim.engine.results import ChunkResult
from fleetsim.engine.timeline import Timeline, spin_up_timeline
from fleetsim.fleet import FleetChunk, FleetPlan

STEPPERS = {"vectorized": vectorized.run_chunk, "agents": agents.run_chunk}
#: Chunks built ahead of the one being stepped, at most (memory stays bounded), each on a thread
#: of its own: with MOVES' sample days a chunk takes longer to build (its trips sampled and laid
#: on the steps) than to step, so two builders keep the stepper fed (benchmarks/README.md).
BUILD_AHEAD = 2


def build_chunk(plan: FleetPlan, timeline: Timeline, gi: int, start: int, stop: int,
                engine: str = "vectorized"):
    """Vehicles ``start..stop`` of group ``gi``, their activity (their own trips) and their
    loads at the start of day 1 (``chunk.initial_load_g``: after the activity's spin-up days,
    stepped here by ``engine``, so the spin-up's trips are dropped before the chunk waits to be
    stepped: no output reads them)."""
    chunk = plan.build(gi, start, stop)
    events = activity.chunk_events(plan.scenario, plan.trip_table, chunk, timeline)
    chunk.initial_load_g = day_one_loads(plan.scenario, chunk, engine, events)
    if events is not None:
        events.spin_up = None
    return chunk, events


def prepared_chunks(scenario: Scenario, plan: FleetPlan, timeline: Timeline, chunk_size: int,
                    engine: str = "vectorized"):
    """(group index, chunk, its activity) for every chunk in order, the next one built on a
    thread while the caller steps this one.

    Sampling the fleet and laying the trips on the steps (compiled, GIL released) cost as much
    as stepping with per-vehicle activity, or more; on a second core they no longer add to it.
    :data:`BUILD_AHEAD` chunks ahead at most, so memory stays bounded. The values do not depend
    on where they are built, and the chunks come in order.
    """
    def prepare(gi, start, stop):
        return gi, *build_chunk(plan, timeline, gi, start, stop, engine)

    pool = ThreadPoolExecutor(BUILD_AHEAD, thread_name_prefix="fleetsim-build")
    try:
        ahead: list = []
        for spec in plan.chunks(chunk_size):
            ahead.append(pool.submit(prepare, *spec))
            if len(ahead) > BUILD_AHEAD:
                yield ahead.pop(0).result()
        for future in ahead:
            yield future.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def step_chunk(scenario: Scenario, chunk: FleetChunk, timeline: Timeline, engine: str,
               on_hour=None, events: StepEvents | None = None, on_step=None) -> ChunkResult:
    """Run one chunk of vehicles through the chosen stepper (after its spin-up days, where
    the activity has them: each vehicle then starts day 1 with its own load). ``on_step(n)``,
    where the stepper takes it (the agents'), is called as each park step of the run is
    struck, with the chunk's n vehicles: a progress bar moves within a chunk."""
    if chunk.initial_load_g is None:  # vehicles.parquet records it
        chunk.initial_load_g = day_one_loads(scenario, chunk, engine, events)
    initial = chunk.initial_load_g
    return _step(scenario, chunk, timeline, engine, initial, events,
                 trace_vehicles=scenario.output.trace_vehicles, on_hour=on_hour, on_step=on_step)


def day_one_loads(scenario: Scenario, chunk: FleetChunk, engine: str,
                  events: StepEvents | None) -> np.ndarray:
    """Each vehicle's canister load [g] at the start of day 1: ``[canister] initial_load_g``,
    or what the activity's spin-up days left."""
    if events is not None and events.spin_up is not None:
        return spin_up_loads(scenario, chunk, engine, events.spin_up)
    return np.full(len(chunk), scenario.canister.initial_load_g)


def spin_up_loads(scenario: Scenario, chunk: FleetChunk, engine: str,
                  spin_up: StepEvents) -> np.ndarray:
    """Each vehicle's canister load [g] at the end of its spin-up days (not reported): the
    vectorized stepper's loads alone (:func:`fleetsim.engine.vectorized.final_loads`, the same
    numbers as stepping the days hour by hour); the agents step them as any other days."""
    timeline, initial = spin_up_timeline(scenario), scenario.canister.initial_load_g
    if engine == "vectorized":
        return vectorized.final_loads(chunk, timeline,
                                      pressure_inhg=scenario.environment.pressure_inhg,
                                      initial_load_g=initial, events=spin_up)
    res = _step(scenario, chunk, timeline, engine, initial, spin_up)
    return res.daily["load_end_g"][-1].copy()


def _step(scenario, chunk, timeline, engine, initial_load_g, events, **hooks):
    """The chunk through ``engine``'s stepper; ``hooks`` are the stepper's ``trace_vehicles``,
    ``on_hour`` and ``on_step`` (the agents' only)."""
    # A chunk whose vehicles all stay parked runs the parked path: the same numbers, exactly.
    # The vectorized stepper steps a chunk in well under a second: it takes no on_step.
    if hooks.get("on_step") is None or engine != "agents":
        hooks.pop("on_step", None)
    return STEPPERS[engine](chunk, timeline, pressure_inhg=scenario.environment.pressure_inhg,
                            initial_load_g=initial_load_g,
                            events=None if events is None or events.trivial else events,
                            **hooks)
