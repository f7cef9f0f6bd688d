"""The aggregate method exactly as MOVES5 computes a multiday cold soak (polProcess 112).

``[aggregate] convention = "moves"`` runs this instead of fleetsim's hour-by-hour path
(:mod:`fleetsim.aggregate`). MOVES' rules, from MOVES5's SQL as ``shared/moves/README.md`` gives it:

* MOVES' clock (docs/model.md §8): the park step (t − 1, t] is soak day ``(t − 1) // 24 + 1`` and
  hourID ``(t − 1) % 24 + 1``; the temperature at instant t is that hourID's (instant 0 takes
  hourID 24). The run starts at day 1, hourID 1. :attr:`Timeline.moves_hour_id` is the rule.
* Each day's tank temperatures are its own 24 hourly values (``moves-cold-soak``: MOVES' one-day
  recurrence, started afresh every day, as MOVES repeats one profile).
* TVG is cumulative from hourID 1 up to the day's peak hour only: ``cum(H) = S̄·WR(T₁ → T_H)``
  where ``T_H > T₁`` (0 otherwise); after the peak it stays at ``cum(peak)``. The hourly increments
  are ``max(0, cum(H) − cum(H − 1))`` and TVG(1..H) is their sum (the same as ``cum(H)`` on a
  monotone morning; fleetsim's choice where a morning dips).
* ``X₁(H) = X₀ + TVG(1..H)``; ``Xₙ(H) = (1 − bp)·min(Xₙ₋₁(24), K̄) + TVG(1..H)``: the load
  carried overnight is capped at K̄, then backpurged once.
* Hourly TVV is ``V(X(H)) − V(X(H − 1))`` on warming hours only (never negative); the hour
  before hourID 1 is the previous day's hour 24.
* Hours peak+1 … peak+4 get the peak hour's TVV × 0.02, 0.01, 0.004, 0.0005 (within the day).
* A fleet-wide drive purges ``min(X, K̄)`` by its fraction and restarts the day's TVG window at
  the hour the park resumes (MOVES' soak day 1 "parked since hour I"), carrying the purged X.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numba
import numpy as np

from fleetsim.aggregate.average import BATCHED, AverageVehicle, SoakPaths, drive_purged
from fleetsim.engine.timeline import Drive, Timeline
from fleetsim.physics import tank_temperature
from fleetsim.physics.average_vehicle import TAIL_FACTORS, capped_purge, moves_x_hour
from fleetsim.physics.vapor import tank_vapor_generated


def day_profiles(timeline: Timeline) -> np.ndarray:
    """Tank temperature [°F] of each soak day at hourIDs 1..24, shape (n_days, 24).

    Day d's hourID h is instant 24·d + h. ``ambient``: the clock's own hourly values.
    ``moves-cold-soak``: MOVES' one-day recurrence run on each day's 24 ambient values (and the
    next day's hourID 1, for the last quarter hours), started afresh at that day's hourID 1, as
    MOVES does with its single day.
    """
    n = timeline.n_days
    ambient = timeline.ambient_days_f
    if timeline.tank_model != "moves-cold-soak":
        return timeline.tank_days_f[1: 24 * n + 1].reshape(n, 24)
    return np.stack([tank_temperature.moves_cold_soak(ambient[24 * d + 1: 24 * d + 26])[:24]
                     for d in range(n)])


@dataclass(frozen=True)
class MovesClock:
    """What MOVES' convention reads off a timeline, the same for every path on it.

    Each soak day's profile (:func:`day_profiles`) and peak hour, each park step's day, hour index
    and whether it warms (:func:`step_hours`), and the tail (:func:`moves_tail`). Read-only.
    """

    profiles: np.ndarray
    peaks: np.ndarray
    day: np.ndarray
    h: np.ndarray
    warms: np.ndarray
    tail_of: np.ndarray
    tail_factor: np.ndarray
    #: The TVG windows (:func:`day_windows`) of each fuel and headspace asked for.
    windows: dict = field(default_factory=dict, compare=False)

    def day_windows(self, vehicle: AverageVehicle, pressure_inhg: float) -> np.ndarray:
        """Return MOVES' cumulative TVG windows [g] of the vehicle's days, computed once."""
        key = (vehicle.rvp_psi, vehicle.ethanol_pct, vehicle.headspace_gal, pressure_inhg)
        if key not in self.windows:
            self.windows[key] = _read_only(day_windows(vehicle, self.profiles, self.peaks,
                                                       pressure_inhg=pressure_inhg))
        return self.windows[key]


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


#: The clocks of the timelines in use, by id, each with a weak reference to its timeline (a
#: Timeline holds arrays, so it cannot be a dictionary key): a run's analysis asks for the
#: same clock for every path of every group.
_CLOCKS: dict[int, tuple] = {}


def moves_clock(timeline: Timeline) -> MovesClock:
    """Return the timeline's :class:`MovesClock`, computed once per timeline."""
    hit = _CLOCKS.get(id(timeline))
    if hit is not None and hit[0]() is timeline:
        return hit[1]
    profiles = day_profiles(timeline)
    peaks = peak_hours(profiles)
    clock = MovesClock(profiles, peaks, *step_hours(timeline, profiles),
                       *moves_tail(timeline, peaks))
    for value in (clock.profiles, clock.peaks, clock.day, clock.h, clock.warms, clock.tail_of,
                  clock.tail_factor):
        _read_only(value)
    for key in [k for k, (ref, _) in _CLOCKS.items() if ref() is None]:
        del _CLOCKS[key]  # clocks of timelines that are gone
    _CLOCKS[id(timeline)] = (weakref.ref(timeline), clock)
    return clock


def peak_hours(profiles: np.ndarray) -> np.ndarray:
    """Each day's peak hour index (hourID − 1) as MOVES' TVV-2 finds it.

    MOVES stores ``coldSoakTankTemperature`` as a FLOAT (single precision) and takes
    ``999 − mod(max(round(T, 2)·100000 + (999 − hourID)), 1000)``: the earliest hour of the
    highest temperature rounded to 0.01 °F. Two hours within 0.005 °F of each other are a tie,
    which the earlier wins (the argmax of the unrounded temperature may pick the later).

    Parameters
    ----------
    profiles : numpy.ndarray, shape (n_days, 24)
        Each day's tank temperature at hourIDs 1..24 [°F] (:func:`day_profiles`).

    Returns
    -------
    numpy.ndarray of int, shape (n_days,)
        The peak's hour index, 0..23.

    References
    ----------
    .. [1] EPA MOVES5 MultidayTankVaporVentingCalculator.sql, TVV-2 (PeakHourOfColdSoak);
       database/CreateDefault.sql (ColdSoakTankTemperature.coldSoakTankTemperature float).
    """
    stored = np.asarray(profiles, dtype=np.float32).astype(np.float64)
    return np.round(stored, 2).argmax(axis=1)  # argmax: the first of equal maxima


def step_tank_f(timeline: Timeline) -> np.ndarray:
    """Return the tank temperature [°F] MOVES' convention uses at the end of each park step.

    Its per-day profiles (:func:`day_profiles`), for fleet_hourly's aggregate rows.
    """
    clock = moves_clock(timeline)
    return clock.profiles[clock.day, clock.h]


def step_hours(timeline: Timeline, profiles: np.ndarray):
    """Each park step's soak day and hour index (MOVES' clock: hourID − 1), and whether it warms.

    Its hour hotter than the hour before, the hour before hourID 1 being the previous day's hour 24
    (day 1's: the clock's last day's).
    """
    day, h = np.divmod(timeline.step_hour.astype(np.int64) - 1, 24)
    before = np.where(h > 0, profiles[day, np.maximum(h - 1, 0)], profiles[day - 1, 23])
    return day, h, profiles[day, h] > before


def day_windows(vehicle: AverageVehicle, profiles: np.ndarray, peaks: np.ndarray, *,
                pressure_inhg: float) -> np.ndarray:
    """Return MOVES' cumulative TVG [g] of every day from every first hour.

    ``out[d, s, h]`` is TVG(s+1..h) of day ``d`` counted from hour index ``s`` (MOVES' soak day 1
    parked since hourID s + 1; s = 0 for a day that starts parked), for the day's tank temperatures
    ``profiles[d]`` (:func:`day_profiles`) and its peak hour index ``peaks[d]``
    (:func:`moves_clock`).

    ``cum(h) = S̄·WR(T[s] → T[h])`` for ``s < h <= peak`` where ``T[h] > T[s]``, ``cum(peak)``
    after the peak, 0 before; the increments ``max(0, cum(h) − cum(h − 1))`` summed. Every
    (day, first hour) in one evaluation of the vapor equation.
    """
    n_days = len(profiles)
    hour = np.arange(24)
    start = hour[:, None]
    # Hours counted from each first hour s: s < h <= the day's peak; after it, the peak's.
    counted = (hour[None, None, :] > start[None]) & (hour[None, None, :] <= peaks[:, None, None])
    through = np.minimum(hour[None, None, :], peaks[:, None, None])
    t_from = np.broadcast_to(profiles[:, :, None], (n_days, 24, 24))
    t_to = np.take_along_axis(profiles[:, None, :], np.broadcast_to(
        through, (n_days, 24, 24)).reshape(n_days, 1, -1), axis=2).reshape(n_days, 24, 24)
    after = (hour[None, None, :] > peaks[:, None, None]) & (peaks[:, None, None] > start[None])
    cum = np.where(counted | after, np.asarray(tank_vapor_generated(
        vehicle.rvp_psi, t_from, t_to, headspace_gal=vehicle.headspace_gal,
        ethanol_pct=vehicle.ethanol_pct, pressure_inhg=pressure_inhg, warn_key=None)), 0.0)
    return np.cumsum(np.maximum(0.0, np.diff(cum, axis=2, prepend=0.0)), axis=2)


def moves_states(vehicle: AverageVehicle, timeline: Timeline, *, pressure_inhg: float,
                 initial_x_g: float = 0.0) -> dict[str, np.ndarray]:
    """Return MOVES' X path through the run's park steps (see the module docstring).

    Returns
    -------
    dict of numpy.ndarray, each shape (n_steps,)
        ``tvg_g``, ``backpurge_g``, ``x_start_g`` and ``load_g`` as
        :func:`fleetsim.aggregate.aggregate_states`, plus ``warming`` (where TVV is taken),
        ``tail_of`` (the peak step whose TVV a tail hour takes, −1 elsewhere) and
        ``tail_factor``.

    References
    ----------
    .. [1] EPA MOVES5, MultidayTankVaporVentingCalculator.sql; shared/moves/README.md.
    """
    clock = moves_clock(timeline)
    windows = clock.day_windows(vehicle, pressure_inhg)
    step_day, step_h, warms = clock.day, clock.h, clock.warms
    n = timeline.n_steps
    out = {k: np.zeros(n) for k in ("tvg_g", "backpurge_g", "x_start_g", "load_g")}
    out["warming"] = np.zeros(n, dtype=bool)
    k_bar, bp = vehicle.average_capacity_g, vehicle.backpurge_fraction
    x = base = float(initial_x_g)
    tvg_cum, window_day, resumed = None, -1, False
    for segment in timeline.segments:
        if isinstance(segment, Drive):
            x = drive_purged(x, k_bar, segment.purge_fraction)
            resumed = True
            continue
        for k in range(segment[1], segment[2]):
            day, h = int(step_day[k]), int(step_h[k])
            out["x_start_g"][k] = x
            if resumed or tvg_cum is None:
                # The run's start, or the park after a drive: MOVES' soak day 1 from hour I,
                # the hourID of the instant the park began (hourID 1 from midnight on).
                base, start = x, max(0, h - 1)
                tvg_cum, window_day, resumed = windows[day, start], day, False
            elif day != window_day:
                # The cap applies to the load carried overnight, then the night's backpurge.
                base, out["backpurge_g"][k] = capped_purge(x, k_bar, 1.0 - bp, bp)
                tvg_cum, window_day = windows[day, 0], day
            x, out["tvg_g"][k] = moves_x_hour(base, tvg_cum, h)
            out["load_g"][k] = x
            out["warming"][k] = warms[k]
    out["tail_of"], out["tail_factor"] = clock.tail_of, clock.tail_factor
    return out


def moves_tail(timeline: Timeline, peaks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return MOVES' tail on the clock.

    For each step, the step of its day's peak hour whose TVV it takes a share of (−1 where none: not
    hours peak+1 … peak+4, or the peak is not a park step of the run) and that share
    (:data:`TAIL_FACTORS`). ``peaks``: each day's peak hour index (:func:`day_profiles`' argmax).
    The clock's, so every path on it has the same.
    """
    n = timeline.n_steps
    tail_of, tail_factor = np.full(n, -1), np.zeros(n)
    step_of_hour = {int(t): k for k, t in enumerate(timeline.step_hour)}
    for k, t in enumerate(timeline.step_hour):
        day, h = divmod(int(t) - 1, 24)
        j = h - int(peaks[day])
        peak_step = step_of_hour.get(24 * day + int(peaks[day]) + 1)
        if 1 <= j <= len(TAIL_FACTORS) and peak_step is not None:
            tail_of[k], tail_factor[k] = peak_step, TAIL_FACTORS[j - 1]
    return tail_of, tail_factor


def moves_states_many(vehicle: AverageVehicle, timeline: Timeline, starts: np.ndarray, *,
                      pressure_inhg: float, initial_x_g: float = 0.0) -> SoakPaths:
    """:func:`moves_states` of one park from each step of ``starts`` to the run's end.

    All in one pass over the steps (X from ``initial_x_g`` for the soak since step 0, else 0).

    A soak's first day takes the TVG window from the hour its park began, every later day
    the day's window from hourID 1, which all soaks share; the same operations in the same
    order on each soak's X as :func:`moves_states`, so the same numbers.
    """
    clock = moves_clock(timeline)
    windows = clock.day_windows(vehicle, pressure_inhg)
    starts = np.asarray(starts, dtype=np.int64)
    m, n = len(starts), timeline.n_steps
    out = {k: np.zeros((m, n)) for k in ("tvg_g", "backpurge_g", "x_start_g", "load_g")}
    warming = np.zeros((m, n), dtype=bool)
    k_bar, bp = vehicle.average_capacity_g, vehicle.backpurge_fraction
    _walk_soaks(starts, (clock.day, clock.h, clock.warms), windows,
                (float(initial_x_g), float(k_bar), float(bp)),
                (out["x_start_g"], out["tvg_g"], out["backpurge_g"], out["load_g"], warming))
    # The tail is the clock's, not a soak's: every soak path has the same.
    return SoakPaths(starts, {**out, "warming": warming},
                     {"tail_of": clock.tail_of, "tail_factor": clock.tail_factor})


@numba.njit(cache=True, nogil=True)
def _walk_soaks(starts, clock, windows, vehicle, out):
    """:func:`moves_states_many`'s walk, soak by soak (rows), step by step.

    MOVES' soak day 1 from the hour the park began, each later day its window from hourID 1 after
    the overnight cap and backpurge. The operations of :func:`moves_states`, in its order. ``clock``
    is each step's (day, hour index, warms), ``vehicle`` (initial X, K̄, bp), ``out`` the (x_start,
    tvg, backpurge, load, warming) rows to fill.
    """
    day, h, warm = clock
    initial_x_g, k_bar, bp = vehicle
    x_start, tvg, backpurge, load, warming = out
    n = day.shape[0]
    for i in range(starts.shape[0]):
        k0 = starts[i]
        x = initial_x_g if k0 == 0 else 0.0
        base, window_day, first_hour = 0.0, -1, 0
        for k in range(k0, n):
            d, hour = day[k], h[k]
            x_start[i, k] = x
            if k == k0:
                base, window_day, first_hour = x, d, max(0, hour - 1)
            elif window_day != d:
                base, backpurge[i, k] = capped_purge(x, k_bar, 1.0 - bp, bp)
                window_day, first_hour = d, 0
            x, tvg[i, k] = moves_x_hour(base, windows[window_day, first_hour], hour)
            load[i, k] = x
            warming[i, k] = warm[k]


BATCHED[moves_states] = moves_states_many


@dataclass(frozen=True)
class MovesDay:
    """MOVES' paths of one day (:func:`moves_day`): what TVV-3 and TVV-4 give, before a curve.

    ``x[p, H]``: X of path p (soak day 1 from each initial hour I = p for p < 24, then soak days
    2..5 from hourID 1), ``x1`` its TVGdaily (soak day 1's X of the same initial hour), ``rows``
    where MOVES has the path's row, ``weight[p, H]`` MOVES' share of the path at H, ``tvg``
    each hour's TVG, ``carried`` the overnight backpurge of days 2..5, and the day's tank
    temperatures and peak.
    """

    x: np.ndarray  # (28, 24)
    x1: np.ndarray  # (28, 24)
    rows: np.ndarray  # (28, 24) bool
    weight: np.ndarray  # (28, 24)
    tvg: np.ndarray  # (28, 24)
    carried: np.ndarray  # (4,)
    profile_f: np.ndarray  # (24,)
    peak: int

    def points(self) -> np.ndarray:
        """Every X the day's rows reach (a tabulated curve must hold them)."""
        return self.x[self.rows]


def moves_day(vehicle: AverageVehicle, profile_f: np.ndarray, peak: int, weights, *,
              pressure_inhg: float) -> MovesDay:
    """Return MOVES' paths of one day, TVV-3 and TVV-4 as MOVES' SQL computes them.

    Independent of any run's history: the day's 24 tank temperatures ``profile_f`` (hourIDs
    1..24, :func:`day_profiles`) stand for every soak day, as MOVES' one zone-month does, and the
    shares are MOVES' own ``weights`` (:class:`fleetsim.moves.soak_weights.SoakWeights` of the
    day's dayID). MOVES' rules, each as its SQL has it:

    * Rows: soak day 1 from initial hour I at hour H exists where MOVES' coldSoakInitialHourFraction
      is positive, ``H <= peak`` and ``H != I`` (hour 1 from hour 1 too); soak days 2–5 keep day
      1's rows from I = 1.
    * TVG: ``cum(I, H) = S̄·WR(T_I → T_H)`` where ``T_H > T_I``; the hourly increment is
      ``max(0, cum(I, H) − cum(I, H − 1))``, the hour before counted only where its row exists.
    * ``X₁ = Σ increments I..H``; ``X₂ = (1 − bp)·min(Σ I..24, K̄) + Σ 1..H``;
      ``Xₙ = (1 − bp)·min(Xₙ₋₁ + Σ after H, K̄) + Σ 1..H``.

    References
    ----------
    .. [1] EPA MOVES5 MultidayTankVaporVentingCalculator.sql, TVV-3 and TVV-4.
    """
    t = np.asarray(profile_f, dtype=float)
    hour = np.arange(24)
    w1, days = weights.initial, weights.days
    exists = (w1 > 0) & (hour[:, None] <= peak) & ((hour[:, None] != hour[None, :])
                                                   | (hour[:, None] == 0))  # [H, I]
    rows = exists.T  # [I, H]
    warmer = t[None, :] > t[:, None]  # [I, H]: T_H > T_I
    raw = np.where(warmer, np.asarray(tank_vapor_generated(
        vehicle.rvp_psi, np.broadcast_to(t[:, None], (24, 24)),
        np.broadcast_to(t[None, :], (24, 24)), headspace_gal=vehicle.headspace_gal,
        ethanol_pct=vehicle.ethanol_pct, pressure_inhg=pressure_inhg, warn_key=None)), 0.0)
    before = np.where(rows[:, :-1], raw[:, :-1], 0.0)
    inc = np.where(rows, np.maximum(0.0, raw - np.concatenate([np.zeros((24, 1)), before], 1)),
                   0.0)
    upto = np.where(rows, np.cumsum(np.where(hour[None, :] >= hour[:, None], inc, 0.0), 1), 0.0)
    k_bar, bp = vehicle.average_capacity_g, vehicle.backpurge_fraction
    first = inc[0].cumsum()  # Σ 1..H of the soak from hourID 1
    after = inc[0].sum() - first  # Σ after H
    xs, carried, x = [upto], [], None
    for n in range(2, 6):
        # The load carried overnight is the same at every H (Xₙ₋₁ + Σ after H = Xₙ₋₁(24)).
        held = np.broadcast_to(np.minimum(inc[0].sum() if n == 2 else x + after, k_bar), 24)
        carried.append(bp * float(held[0]))
        x = (1.0 - bp) * held + first
        xs.append(x[None, :])
    later = np.repeat(rows[:1], 4, axis=0)
    return MovesDay(
        x=np.where(np.concatenate([rows, later]), np.concatenate(xs), 0.0),
        x1=np.concatenate([upto, np.repeat(upto[:1], 4, axis=0)]),
        rows=np.concatenate([rows, later]),
        weight=np.concatenate([np.where(rows, w1.T, 0.0), np.where(later, days, 0.0)]),
        tvg=np.concatenate([inc, np.where(later, inc[0][None, :], 0.0)]),
        carried=np.array(carried), profile_f=t, peak=int(peak))


def moves_hourly_tvv(day: MovesDay, curve,
                     leak: tuple[float, float] | None = None) -> dict[str, np.ndarray]:
    """Return MOVES' HourlyTVV of one day [g per vehicle] on ``curve``: TVV-5 to TVV-7.

    * Cumulative TVV ``max(0, (1 − lf)·V(X) + lf·k·TVGdaily)`` with ``leak = (lf, k)`` (TVV-5);
      the hourly TVV its increase over the hour before's row of the same path (0 where that row
      is absent), at least 0, and 0 where the tank does not warm (TVV-6; hourID 1 follows
      hourID 24).
    * ``HourlyTVV(H) = Σ_I TVV₁(I, H)·w₁(H, I) + Σₙ TVVₙ(H)·Dₙ(H)`` for H up to the peak; hours
      peak + 1 … peak + 4 are ``HourlyTVV(peak)`` × 0.02, 0.01, 0.004, 0.0005 (TVV-7), later 0.

    Returns
    -------
    dict of numpy.ndarray, each shape (24,)
        ``tvv_g`` (HourlyTVV), and ``tvg_g``, ``backpurge_g`` (the overnight backpurge, at hourID
        1) weighted by the same shares, and ``load_g``, the mean X of the weighted paths.

    References
    ----------
    .. [1] EPA MOVES5 MultidayTankVaporVentingCalculator.sql, TVV-5 to TVV-7.
    """
    hour = np.arange(24)
    hourly = (_hourly_vented(day, curve, leak) * day.weight).sum(axis=0)
    peak = day.peak
    tail = np.zeros(24)
    for j, factor in enumerate(TAIL_FACTORS, start=1):
        if peak + j < 24:
            tail[peak + j] = hourly[peak] * factor
    total = day.weight.sum(axis=0)
    backpurge = np.zeros(24)
    backpurge[0] = float(day.carried @ day.weight[24:, 0])
    return {"tvv_g": np.where(hour <= peak, hourly, tail),
            "tvg_g": (day.weight * day.tvg).sum(axis=0), "backpurge_g": backpurge,
            "load_g": np.divide((day.weight * day.x).sum(axis=0), total, out=np.zeros(24),
                                where=total > 0)}


def _hourly_vented(day: MovesDay, curve, leak):
    """Return TVV-5 and TVV-6 on the day's paths.

    The cumulative TVV, then each hour's increase over the hour before's row of the same path,
    where the tank warms.
    """
    rows, t = day.rows, day.profile_f
    cum = np.zeros(rows.shape)
    cum[rows] = np.asarray(curve(day.x[rows]), dtype=float)
    if leak is not None:
        lf, k = leak
        cum = (1.0 - lf) * cum + lf * k * day.x1
    cum = np.where(rows, np.maximum(0.0, cum), 0.0)
    prior = np.roll(cum, 1, axis=1)  # hourID 1's prior hour is hourID 24 of the same path
    warms = t > np.roll(t, 1)
    return np.where(rows & warms[None, :], np.maximum(0.0, cum - prior), 0.0)


def moves_days(vehicle: AverageVehicle, timeline: Timeline, weights_of_day, *,
               pressure_inhg: float) -> list[MovesDay]:
    """Return :func:`moves_day` of each day of the run.

    ``weights_of_day(d)``: MOVES' weights of run day d (its dayID's, for its temperatures:
    :func:`fleetsim.moves.soak_weights.soak_weights`).
    """
    clock = moves_clock(timeline)
    return [moves_day(vehicle, clock.profiles[d], int(clock.peaks[d]), weights_of_day(d),
                      pressure_inhg=pressure_inhg) for d in range(timeline.n_days)]


def moves_weighted(days: list[MovesDay], curve, timeline: Timeline,
                   leak: tuple[float, float] | None = None) -> dict[str, np.ndarray]:
    """:func:`moves_hourly_tvv` of each day of the run (:func:`moves_days`), on its park steps."""
    clock = moves_clock(timeline)
    by_day = [moves_hourly_tvv(day, curve, leak) for day in days]
    return {key: np.stack([v[key] for v in by_day])[clock.day, clock.h]
            for key in ("tvg_g", "tvv_g", "backpurge_g", "load_g")}


def day_ambient_f(timeline: Timeline, d: int) -> np.ndarray:
    """Run day d's ambient temperature [°F] at hourIDs 1..24 (instants 24·d + 1 … 24·d + 24)."""
    return timeline.ambient_days_f[24 * d + 1: 24 * d + 25]
