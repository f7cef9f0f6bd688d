"""The aggregate (DELTA / MOVES) method: the fleet as one average vehicle (report IV.b; MOVES).

State X is the equivalent cumulative TVG, a position on the group's TVG–TVV curve. A warming hour
moves X along the curve and vents the curve's increase; a cooling hour clamps X at the average
capacity K̄ (vapor past it was vented and is never recovered) and backpurges by the drop, as
MOVES' ``(1 − bp)·min(X, K̄)`` does per full cooling leg. A drive purges ``min(X, K̄)`` likewise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np

from fleetsim.engine.timeline import Drive, Timeline
from fleetsim.physics.average_vehicle import capped_purge, x_hour
from fleetsim.physics.canister import backpurge_factor
from fleetsim.physics.vapor import tank_vapor_generated

Curve = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class AverageVehicle:
    """The aggregate method's single vehicle: weighted-average headspace and capacity, fuel, bp."""

    headspace_gal: float
    average_capacity_g: float
    backpurge_fraction: float
    rvp_psi: float
    ethanol_pct: float
    tank_gal: float = float("nan")  # for MOVES' averaging of tank and fill (NaN: not known)
    fill_fraction: float = float("nan")


def aggregate_states(vehicle: AverageVehicle, timeline: Timeline, *, pressure_inhg: float,
                     initial_x_g: float = 0.0) -> dict[str, np.ndarray]:
    """X through the timeline; it does not depend on the curve, only the vented mass does.

    Returns
    -------
    dict of numpy.ndarray, each shape (n_steps,)
        ``tvg_g``, ``backpurge_g`` (mass removed from X by backpurge), ``x_start_g`` and
        ``load_g`` (X before and after the step) [g].
    """
    tvg = np.atleast_1d(tank_vapor_generated(
        vehicle.rvp_psi, timeline.t_prev_f, timeline.t_now_f, headspace_gal=vehicle.headspace_gal,
        ethanol_pct=vehicle.ethanol_pct, pressure_inhg=pressure_inhg, warn_key=None))
    n = timeline.n_steps
    out = {k: np.zeros(n) for k in ("tvg_g", "backpurge_g", "x_start_g", "load_g")}
    k_bar = vehicle.average_capacity_g
    warms, retained = _hour_terms(vehicle, timeline)
    x = float(initial_x_g)
    for segment in timeline.segments:
        if isinstance(segment, Drive):
            x = drive_purged(x, k_bar, segment.purge_fraction)
            continue
        for k in range(segment[1], segment[2]):
            out["x_start_g"][k] = x
            x, out["tvg_g"][k], out["backpurge_g"][k] = x_hour(x, warms[k], tvg[k], retained[k],
                                                               k_bar)
            out["load_g"][k] = x
    return out


def drive_purged(x_g: float, k_bar_g: float, purge_fraction: float) -> float:
    """X after a fleet-wide drive: ``min(X, K̄)·(1 − purge fraction)`` (docs/model.md §6)."""
    return capped_purge(x_g, k_bar_g, 1.0 - purge_fraction, purge_fraction)[0]


def _hour_terms(vehicle: AverageVehicle, timeline: Timeline) -> tuple[np.ndarray, np.ndarray]:
    """Return each step's direction and retained share.

    Direction 1 warming, −1 cooling, 0 flat; retained share 1 where it does not cool: the terms
    :func:`~fleetsim.physics.average_vehicle.x_hour` takes.
    """
    t_prev, t_now = timeline.t_prev_f, timeline.t_now_f
    retained = np.ones(timeline.n_steps)
    for k in np.flatnonzero(t_now < t_prev):
        retained[k] = float(backpurge_factor(vehicle.backpurge_fraction, t_prev[k] - t_now[k],
                                             timeline.reference_drop_f[k]))
    return np.sign(t_now - t_prev).astype(np.int64), retained


def warming_steps(states: dict[str, np.ndarray]) -> np.ndarray:
    """Where an X path takes its TVV.

    MOVES' path says (its warming hours); fleetsim's own warms where it generates vapor.
    """
    warming = states.get("warming")
    return states["tvg_g"] > 0 if warming is None else warming


def daily_vented(states: dict[str, np.ndarray], curve: Curve, timeline: Timeline) -> np.ndarray:
    """TVV [g] of each day of the run along an X path on ``curve`` (:func:`vented`, summed)."""
    return np.bincount(timeline.step_day, weights=vented(states, curve),
                       minlength=timeline.n_days)


def vented(states: dict[str, np.ndarray], curve: Curve,
           leak: tuple[float, float] | None = None) -> np.ndarray:
    """TVV of each step: the curve's increase over the warming steps, ``curve(X') − curve(X)``.

    States from :func:`fleetsim.aggregate.moves.moves_states` say which steps are warming and
    which take a share of the day's peak-hour TVV (MOVES' tail); fleetsim's own path warms
    where it generates vapor and has no tail. ``leak = (lf, k)`` blends MOVES' leakers in,
    ``(1 − lf)·TVV + lf·k·TVG``, before the tail takes its share of the peak hour (MOVES
    multiplies the blended peak hour; docs/model.md §8). States may be stacked (one row a path,
    steps along the last axis; the tail, the clock's, is the same for every row): the curve is
    then called once for all of them.
    """
    warming = warming_steps(states)
    tvv = np.zeros(warming.shape)
    tvv[warming] = np.maximum(0.0, np.asarray(curve(states["load_g"][warming]))
                              - np.asarray(curve(states["x_start_g"][warming])))
    if leak is not None:
        lf, k = leak
        tvv = (1.0 - lf) * tvv + lf * k * states["tvg_g"]
    tail_of = states.get("tail_of")
    if tail_of is not None:
        tail = tail_of >= 0
        tvv[..., tail] = tvv[..., tail_of[tail]] * states["tail_factor"][tail]
    return tvv


def run_aggregate(vehicle: AverageVehicle, curve: Curve, timeline: Timeline, *,
                  pressure_inhg: float, initial_x_g: float = 0.0) -> dict[str, np.ndarray]:
    """Step the average vehicle through the timeline.

    Parameters
    ----------
    vehicle : AverageVehicle
    curve : callable
        Cumulative TVV [g] as a function of equivalent cumulative TVG X [g] (the group's weighted
        curve, its fitted hyperbola, or a published set); called on arrays.
    timeline : Timeline
    pressure_inhg : float
        Barometric pressure [inHg].
    initial_x_g : float
        X at the start [g] (the scenario's initial canister load).

    Returns
    -------
    dict of numpy.ndarray, each shape (n_steps,)
        ``tvg_g``, ``tvv_g``, ``backpurge_g`` and ``load_g`` (X after the step).

    References
    ----------
    .. [1] DELTA report, sections III.d.ii (Figures 3–8) and IV.b (Figure 11).
    .. [2] EPA MOVES5, MultidayTankVaporVentingCalculator.sql.
    """
    states = aggregate_states(vehicle, timeline, pressure_inhg=pressure_inhg,
                              initial_x_g=initial_x_g)
    return {"tvg_g": states["tvg_g"], "tvv_g": vented(states, curve),
            "backpurge_g": states["backpurge_g"], "load_g": states["load_g"]}


def moves_daily_x(tvg_day_g: float, average_capacity_g: float, backpurge_fraction: float,
                  days: int) -> np.ndarray:
    """Return MOVES' daily recurrence ``X₁ = TVG_day``, ``Xₙ = (1 − bp)·min(Xₙ₋₁, K̄) + TVG_day``.

    Valid for a diurnal profile whose minimum is its first hour (docs/model.md §6).
    """
    x = np.empty(days)
    x[0] = tvg_day_g
    for n in range(1, days):
        x[n] = capped_purge(x[n - 1], average_capacity_g, 1.0 - backpurge_fraction,
                            backpurge_fraction)[0] + tvg_day_g
    return x


#: Path keys that are the clock's, the same for every soak start (MOVES' tail).
CLOCK_KEYS = ("tail_of", "tail_factor")


@dataclass(frozen=True)
class SoakPaths:
    """The average vehicle's X paths from each soak start, stacked.

    ``states[key][i]`` is the path of the soak from step ``starts[i]`` (keys as
    :func:`aggregate_states`' or MOVES' ``moves_states``'), and ``clock`` the keys every path shares
    (MOVES' tail).
    """

    starts: np.ndarray  # (m,) soak starts [step], ascending
    states: dict[str, np.ndarray]  # key -> (m, n_steps)
    clock: dict[str, np.ndarray] = field(default_factory=dict)  # key -> (n_steps,)
    #: The average vehicle walked (MOVES' weights recompute its paths on MOVES' own days).
    vehicle: AverageVehicle | None = None

    def row(self, i: int) -> dict[str, np.ndarray]:
        """Return the path of the ``i``-th start, as the one-soak path function gives it."""
        return {**{key: v[i] for key, v in self.states.items()}, **self.clock}

    def stacked(self) -> dict[str, np.ndarray]:
        """Every path at once, for :func:`vented` (one row a path)."""
        return {**self.states, **self.clock}

    def cut(self, offset: int) -> SoakPaths:
        """Return the paths from step ``offset`` on.

        A clock of spin-up and run cut to the run's steps; the tail's peak steps renumbered, −1
        where the peak falls before the cut.
        """
        clock = {key: v[offset:] for key, v in self.clock.items()}
        if "tail_of" in clock:
            tail = clock["tail_of"]
            clock["tail_of"] = np.where(tail >= offset, tail - offset, -1)
        return SoakPaths(self.starts, {key: v[:, offset:] for key, v in self.states.items()},
                         clock, self.vehicle)

    @classmethod
    def of(cls, starts: np.ndarray, paths: list[dict[str, np.ndarray]]) -> SoakPaths:
        """One path per start stacked (the clock's keys taken from the first)."""
        first = paths[0] if paths else {}
        return cls(np.asarray(starts, dtype=np.int64),
                   {key: np.stack([p[key] for p in paths]) for key in first
                    if key not in CLOCK_KEYS},
                   {key: first[key] for key in CLOCK_KEYS if key in first})


def soak_paths(path, vehicle: AverageVehicle, timeline: Timeline, shares: np.ndarray, *,
               pressure_inhg: float, initial_x_g: float = 0.0) -> SoakPaths:
    """Return the average vehicle's X path from every soak start the fleet's activity has.

    Under per-vehicle activity the aggregate sees the fleet as MOVES does: one average vehicle
    per soak, weighted by the share of the fleet in it. ``shares[k, k0]`` is the share of the
    vehicles parked in step k whose soak began at step k0 (the per-vehicle run's own soak
    starts, as MOVES' coldSoakInitialHourFraction); a soak after a trip starts from X = 0
    (MOVES' soak day 1), the soak since the run's start from the initial load. ``path`` is the
    convention's path function (:func:`aggregate_states` or MOVES' ``moves_states``).
    """
    starts = np.flatnonzero(shares.sum(axis=0) > 0)
    many = BATCHED.get(getattr(path, "func", path))
    if many is not None:  # every soak start in one pass over the steps (the same numbers)
        paths = many(vehicle, timeline, starts, pressure_inhg=pressure_inhg,
                     initial_x_g=initial_x_g)
        return dataclasses.replace(paths, vehicle=vehicle)
    return SoakPaths.of(starts, [path(vehicle, dataclasses.replace(
        timeline, segments=(("park", int(k0), timeline.n_steps),)), pressure_inhg=pressure_inhg,
        initial_x_g=initial_x_g if k0 == 0 else 0.0) for k0 in starts])


def aggregate_states_many(vehicle: AverageVehicle, timeline: Timeline, starts: np.ndarray, *,
                          pressure_inhg: float, initial_x_g: float = 0.0) -> SoakPaths:
    """Walk :func:`aggregate_states` of one park from each step of ``starts`` to the run's end.

    X starts from ``initial_x_g`` for the soak since step 0, else 0; all soaks in one pass over
    the steps: the same operations in the same order on each soak's X, so the same numbers.
    """
    tvg = np.atleast_1d(tank_vapor_generated(
        vehicle.rvp_psi, timeline.t_prev_f, timeline.t_now_f, headspace_gal=vehicle.headspace_gal,
        ethanol_pct=vehicle.ethanol_pct, pressure_inhg=pressure_inhg, warn_key=None))
    starts = np.asarray(starts, dtype=np.int64)
    m, n = len(starts), timeline.n_steps
    out = {k: np.zeros((m, n)) for k in ("tvg_g", "backpurge_g", "x_start_g", "load_g")}
    warms, retained = _hour_terms(vehicle, timeline)
    _walk_soaks(starts, (warms, tvg, retained), float(initial_x_g),
                float(vehicle.average_capacity_g),
                (out["x_start_g"], out["tvg_g"], out["backpurge_g"], out["load_g"]))
    return SoakPaths(starts, out)


@numba.njit(cache=True, nogil=True)
def _walk_soaks(starts, hours, initial_x_g, k_bar, out):
    """:func:`aggregate_states_many`'s walk, soak by soak (rows), step by step.

    Each step :func:`~fleetsim.physics.average_vehicle.x_hour`. ``hours`` is (direction, TVG,
    retained) per step; ``out`` the (x_start, tvg, backpurge, load) rows to fill.
    """
    warms, tvg, retained = hours
    x_start, tvg_out, backpurge, load = out
    n = warms.shape[0]
    for i in range(starts.shape[0]):
        k0 = starts[i]
        x = initial_x_g if k0 == 0 else 0.0
        for k in range(k0, n):
            x_start[i, k] = x
            x, tvg_out[i, k], backpurge[i, k] = x_hour(x, warms[k], tvg[k], retained[k], k_bar)
            load[i, k] = x


#: Path functions -> their batched form over soak starts (aggregate/moves.py adds its own).
BATCHED: dict = {aggregate_states: aggregate_states_many}


def mixed(paths: SoakPaths, shares: np.ndarray, curve: Curve,
          leak: tuple[float, float] | None = None) -> dict[str, np.ndarray]:
    """Fleet means per vehicle of the soak paths weighted by their shares.

    ``load_g`` is the mean X of the parked vehicles; ``leak`` as :func:`vented`. Every path is
    vented at once; the weighted sums run over the paths in order (a reduction down the stack's rows
    adds row after row).
    """
    n = shares.shape[0]
    if not len(paths.starts):
        return {k: np.zeros(n) for k in ("tvg_g", "tvv_g", "backpurge_g", "load_g")}
    share = np.ascontiguousarray(shares[:, paths.starts].T)
    out = {"tvv_g": (share * vented(paths.stacked(), curve, leak)).sum(axis=0)}
    for key in ("tvg_g", "backpurge_g", "load_g"):
        out[key] = (share * paths.states[key]).sum(axis=0)
    parked = share.sum(axis=0)
    out["load_g"] = np.divide(out["load_g"], parked, out=np.zeros(n), where=parked > 0)
    return out
