"""Per-vehicle activity: each vehicle's own trips, from a trip table or MOVES' sample vehicle-days.

This module turns ``[activity]`` into per-vehicle event arrays; it holds no simulation. The
``agents`` stepper turns them into SimPy timeouts, the ``vectorized`` one into kernel arguments;
both apply the rule of :func:`fleetsim.physics.trips.trip_step_effects`.

* **Trip tables** (``trips = "trips.csv"``): one row per trip, ``vehicle_id``, ``day`` (from 1),
  ``start_min`` (minutes after that day's midnight) and ``duration_min``, optionally ``group``
  (needed only when two groups share an id). A trip may run past midnight. Overlapping trips of
  one vehicle, an unknown vehicle, a negative duration and a trip outside the run are errors
  naming the file, row and column.
* **MOVES sample** (``source = "moves-sample"``): each vehicle-day is a day of MOVES' sample
  vehicle-days (``fleetsim/moves/data``), and whether it starts follows MOVES' soak chain
  (:class:`fleetsim.moves.sample_days.SoakChain`, by weekday or weekend): day 1 is drawn from
  the chain's stationary shares (drove, or parked exactly 1, 2, 3, 4, 5+ days: MOVES' E), and
  after it a car that drove stays parked with q = E1/(1 − F1) = 0.0203, one parked k days with
  E(k+1)/E(k) (0.80, 0.60, 0.71), and with F5 = 0.93 from 4 days on. So on every day the share
  not started is F1 (0.127) and the shares parked exactly 1…4 and 5+ days are MOVES' E. The
  chain starts ``spin_up_days`` before day 1 (docs/conventions.md, "Spin-up days"), so a
  vehicle parked for days at day 1 was simulated parked on them. A started day takes a
  started sample day of the same dayID (drawn uniformly) with its key-on and key-off minutes.
  Draws come from ``SeedSequence(seed, spawn_key=(ACTIVITY_KEY, group, block))`` in blocks of
  the fleet's sampling block: a vehicle's days depend only on the seed, its group and its
  index.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
import pandas as pd

from fleetsim.draws import block_draws
from fleetsim.errors import FleetsimInputError, describe_cell, input_file
from fleetsim.moves.sample_days import (
    moves_day_id,
    moves_sample,
    sample_source_type,
    soak_chain,
)
from fleetsim.physics.trips import (
    TABLE_MINUTES,
    retention_table,
    tabled_retention,
    trip_steps,
)
from fleetsim.tables import check_csv_rows

ACTIVITY_KEY = 0xAC71  # spawn-key namespace of activity draws (never the fleet's own)
TRIP_COLUMNS = ("vehicle_id", "day", "start_min", "duration_min")


@dataclass
class Trips:
    """The trips of a chunk's vehicles, vehicle by vehicle (CSR), in time order [h, min]."""

    offsets: np.ndarray  # (n_vehicles + 1,)
    start_h: np.ndarray
    end_h: np.ndarray
    duration_min: np.ndarray

    @property
    def n_vehicles(self) -> int:
        return len(self.offsets) - 1


def moves_sample_trips(seed: int, gi: int, start: int, stop: int, n_days: int,
                       first_day: str, spin_up_days: int = 0,
                       source_type: int = 21) -> tuple[Trips, Trips]:
    """Vehicles ``start..stop`` of group ``gi`` drive MOVES sample days (module docstring):
    the trips of the ``spin_up_days`` before day 1 (hours from the spin-up's start) and those
    of the run (hours from the run's start); :func:`spin_up_and_run_trips` split at day 1."""
    trips = spin_up_and_run_trips(seed, gi, start, stop, n_days, first_day, spin_up_days,
                                  source_type)
    return split_trips(trips, 24.0 * spin_up_days)


def spin_up_and_run_trips(seed: int, gi: int, start: int, stop: int, n_days: int,
                          first_day: str, spin_up_days: int = 0, source_type: int = 21) -> Trips:
    """The MOVES sample days of the spin-up and the run, on one clock from the spin-up's start
    [h]. The chain runs through both: its first day, the spin-up's (or the run's), is drawn
    from the stationary shares. A spin-up trip still under way at the run's start ends there
    (the run starts parked; its purge falls in the spin-up's last step). ``source_type``: whose
    sample days and soak chain (:func:`fleetsim.moves.sample_days.sample_source_type`)."""
    return _sample_trips(seed, gi, start, stop, spin_up_days + n_days,
                         moves_day_id(first_day, np.arange(-spin_up_days, n_days)),
                         24.0 * spin_up_days, source_type)


def split_trips(trips: Trips, hour: float) -> tuple[Trips, Trips]:
    """The trips starting before ``hour`` (which end there at the latest) and those after it,
    on a clock that starts at ``hour``."""
    vehicle = np.repeat(np.arange(trips.n_vehicles), np.diff(trips.offsets))
    before = trips.start_h < hour
    parts = []
    for mask, shift in ((before, 0.0), (~before, hour)):
        counts = np.bincount(vehicle[mask], minlength=trips.n_vehicles)
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        parts.append(Trips(offsets, trips.start_h[mask] - shift, trips.end_h[mask] - shift,
                           trips.duration_min[mask]))
    return parts[0], parts[1]


def _sample_trips(seed: int, gi: int, start: int, stop: int, n_days: int,
                  day_ids: np.ndarray, cut_h: float, source_type: int = 21) -> Trips:
    """The chosen sample days' trips; one under way at hour ``cut_h`` ends there."""
    sample = moves_sample(sample_source_type(source_type))
    u = block_draws(seed, (ACTIVITY_KEY, gi), start, stop,
                    lambda rng, n: rng.random((n, n_days, 2)))
    ids = sorted(sample)
    # The sample's days of both types in one array: type t's started days are rows
    # day_base[t] .. of all_offsets, their trips slices of all_start / all_duration.
    day_base = np.cumsum([0] + [len(sample[i].offsets) - 1 for i in ids[:-1]])
    trip_base = np.cumsum([0] + [len(sample[i].start_min) for i in ids[:-1]])
    all_offsets = np.concatenate([sample[i].offsets[:-1] + tb for i, tb in zip(ids, trip_base)]
                                 + [[sum(len(sample[i].start_min) for i in ids)]])
    all_start = np.concatenate([sample[i].start_min for i in ids])
    all_duration = np.concatenate([sample[i].duration_min for i in ids])
    kind = np.array([ids.index(int(x)) for x in day_ids], dtype=np.int64)
    n_started = np.array([len(sample[i].offsets) - 1 for i in ids], dtype=np.int64)
    chains = [soak_chain(i, sample_source_type(source_type)) for i in ids]
    # stay[t, k]: P(parked today | parked exactly k days yesterday), k = 0 (drove) … 5 (5+);
    # first[t]: the stationary shares of drove, parked 1 … 5+, cumulated (day 1's draw).
    stay = np.array([[c.q, *c.stay] for c in chains])
    first = np.cumsum([[1.0 - c.f[0], *c.e] for c in chains], axis=1)
    chosen = np.empty((stop - start, n_days), dtype=np.int64)
    counts = np.zeros(stop - start + 1, dtype=np.int64)
    _choose_days(u, kind, (n_started, day_base.astype(np.int64), all_offsets.astype(np.int64)),
                 (stay, first), chosen, counts)
    offsets = np.cumsum(counts).astype(np.int64)
    a, b, duration = np.empty(offsets[-1]), np.empty(offsets[-1]), np.empty(offsets[-1])
    _copy_trips(chosen, (all_offsets.astype(np.int64), all_start, all_duration), offsets,
                float(cut_h), (a, b, duration))
    return Trips(offsets, a, b, duration)


@numba.njit(cache=True, nogil=True)
def _choose_days(u, kind, sample, chain, chosen, counts):
    """Each vehicle's days along MOVES' soak chain (:class:`SoakChain`): day 1 drawn from the
    stationary shares, then start or stay parked with the chain's probabilities; a started day
    takes a started sample day of its type. ``counts[v + 1]`` is the vehicle's trips.
    ``sample`` is (n_started, day_base, all_offsets) of :func:`_sample_trips`, ``chain`` its
    (stay, first)."""
    n_started, day_base, all_offsets = sample
    stay, first = chain
    n, n_days = chosen.shape
    for v in range(n):
        parked_days = 0
        total = 0
        for d in range(n_days):
            t = kind[d]
            if d == 0:  # the state of day 1: drove (0) or parked exactly 1 … 5+ days
                k = 0
                while k < first.shape[1] - 1 and u[v, 0, 0] >= first[t, k]:
                    k += 1
                parked = k > 0
                parked_days = k
            else:
                parked = u[v, d, 0] < stay[t, min(parked_days, stay.shape[1] - 1)]
                parked_days = min(parked_days + 1, 5) if parked else 0
            if not parked:
                pick = min(int(u[v, d, 1] * n_started[t]), n_started[t] - 1)
                row = day_base[t] + pick
                chosen[v, d] = row
                total += all_offsets[row + 1] - all_offsets[row]
            else:
                chosen[v, d] = -1
        counts[v + 1] = total


@numba.njit(cache=True, nogil=True)
def _copy_trips(chosen, sample, offsets, cut_h, out):
    """The chosen days' trips, vehicle by vehicle, days in order: a = 24·d + key-on/60,
    b = a + minutes/60; a trip under way at ``cut_h`` ends there (b = cut_h, its minutes
    (cut_h − a)·60). ``sample`` is the sample's (all_offsets, all_start, all_duration),
    ``out`` the (start_h, end_h, duration) to fill."""
    all_offsets, all_start, all_duration = sample
    start_h, end_h, duration = out
    n, n_days = chosen.shape
    for v in range(n):
        j = offsets[v]
        for d in range(n_days):
            row = chosen[v, d]
            if row < 0:
                continue
            for s in range(all_offsets[row], all_offsets[row + 1]):
                a = 24.0 * d + all_start[s] / 60.0
                minutes = all_duration[s]
                b = a + minutes / 60.0
                if a < cut_h < b:
                    b, minutes = cut_h, (cut_h - a) * 60.0
                start_h[j], end_h[j], duration[j] = a, b, minutes
                j += 1


def read_trip_table(path: Path, key: str, groups: list[tuple[str, np.ndarray]],
                    n_hours: int) -> pd.DataFrame:
    """Read and check a trip table against the fleet.

    Parameters
    ----------
    groups : list of (name, vehicle ids)
        Each group's vehicle ids in vehicle order (a table's own, or the run's numbering).

    Returns
    -------
    pandas.DataFrame
        ``gi``, ``index`` (the vehicle within its group), ``start_h``, ``end_h``,
        ``duration_min``, ``day`` (0-based), sorted by vehicle and time.
    """
    path = input_file(key, path)
    check_csv_rows(path, key)
    df = pd.read_csv(path, index_col=False, dtype={"vehicle_id": str, "group": str},
                     keep_default_na=False, na_values=[""])
    allowed = (*TRIP_COLUMNS, "group")
    for col in df.columns:
        if col not in allowed:
            raise FleetsimInputError(f"{key}: {path.name}: unknown column {col!r}; allowed: "
                                     f"{', '.join(allowed)}")
    for col in TRIP_COLUMNS:
        if col not in df:
            raise FleetsimInputError(f"{key}: {path.name}: missing column {col!r}; needs "
                                     f"{', '.join(TRIP_COLUMNS)}")
    n_days = n_hours // 24

    def bad(i, col, what):
        raise FleetsimInputError(f"{key}: {path.name}: row {i + 2} column {col}: {what}, got "
                                 f"{describe_cell(df[col].iloc[i])}")

    values = {}
    for col in ("day", "start_min", "duration_min"):
        v = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        for i in np.flatnonzero(~np.isfinite(v))[:1]:
            bad(i, col, "must be a number")
        values[col] = v
    for i in np.flatnonzero((values["day"] < 1) | (values["day"] > n_days)
                            | (values["day"] != np.round(values["day"])))[:1]:
        bad(i, "day", f"must be a whole day of the run, 1..{n_days}")
    for i in np.flatnonzero((values["start_min"] < 0) | (values["start_min"] >= 1440))[:1]:
        bad(i, "start_min", "must be minutes after the day's midnight, in [0, 1440)")
    for i in np.flatnonzero(values["duration_min"] < 0)[:1]:
        bad(i, "duration_min", "must be >= 0 (a negative duration)")
    start_h = 24.0 * (values["day"] - 1) + values["start_min"] / 60.0
    end_h = start_h + values["duration_min"] / 60.0
    for i in np.flatnonzero(end_h > n_hours)[:1]:
        bad(i, "duration_min", f"the trip ends after the run's {n_hours} hours (a trip outside "
                               "the run)")
    gis, idxs = _table_vehicles(df, groups, bad)
    out = pd.DataFrame({"gi": gis, "index": idxs, "start_h": start_h, "end_h": end_h,
                        "duration_min": values["duration_min"],
                        "day": (values["day"] - 1).astype(np.int64), "row": np.arange(len(df))})
    out = out.sort_values(["gi", "index", "start_h", "end_h"], kind="stable").reset_index(
        drop=True)
    same = (out.gi.to_numpy()[1:] == out.gi.to_numpy()[:-1]) & (
        out["index"].to_numpy()[1:] == out["index"].to_numpy()[:-1])
    overlap = same & (out.start_h.to_numpy()[1:] < out.end_h.to_numpy()[:-1])
    for j in np.flatnonzero(overlap)[:1]:
        r1, r2 = int(out.row.iloc[j]), int(out.row.iloc[j + 1])
        bad(max(r1, r2), "start_min", f"overlaps the vehicle's trip of row {min(r1, r2) + 2}")
    return out


def _table_vehicles(df: pd.DataFrame, groups: list[tuple[str, np.ndarray]], bad
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Each trip row's group and vehicle within it, from its ``vehicle_id`` (and ``group``,
    where the id alone is in more than one group); ``bad(row, column, what)`` refuses a row."""
    ids = df["vehicle_id"].map(lambda v: "" if pd.isna(v) else str(v).strip())
    lookup: dict[str, list[tuple[int, int]]] = {}
    for gi, (_, vehicle_ids) in enumerate(groups):
        for idx, vid in enumerate(vehicle_ids):
            lookup.setdefault(str(vid), []).append((gi, idx))
    names = {name: gi for gi, (name, _) in enumerate(groups)}
    gis, idxs = np.zeros(len(df), dtype=np.int64), np.zeros(len(df), dtype=np.int64)
    for i, vid in enumerate(ids):
        found = lookup.get(vid, [])
        if "group" in df and not pd.isna(df["group"].iloc[i]):
            g = str(df["group"].iloc[i])
            if g not in names:
                bad(i, "group", f"not a group of the scenario ({', '.join(names)})")
            found = [f for f in found if f[0] == names[g]]
        if not found:
            bad(i, "vehicle_id", "not a vehicle of the fleet")
        if len(found) > 1:
            bad(i, "vehicle_id", "is in more than one group; add a group column")
        gis[i], idxs[i] = found[0]
    return gis, idxs


def table_trips(table: pd.DataFrame, gi: int, start: int, stop: int) -> Trips:
    """A trip table's trips of vehicles ``start..stop`` of group ``gi``."""
    mine = table[(table.gi == gi) & (table["index"] >= start) & (table["index"] < stop)]
    counts = np.bincount(mine["index"].to_numpy() - start, minlength=stop - start)
    return Trips(np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
                 mine.start_h.to_numpy(), mine.end_h.to_numpy(), mine.duration_min.to_numpy())


#: Weights enter the soak-start table as integers in units of 2^-50 of the fleet: sums of
#: integers below 2^53 are exact in float64, so the table is the same for any chunking.
SOAK_WEIGHT_SCALE = 2.0 ** 50


@dataclass
class StepEvents:
    """A chunk's activity laid on the park steps: what both steppers consume."""

    parked: np.ndarray  # (n_steps, n) uint8: 1 where the vehicle is parked in the step
    purge_offsets: np.ndarray  # (n_steps + 1,): purges after step k at purge_offsets[k]..[k+1]
    purge_vehicle: np.ndarray  # vehicle of each purge, in trip order within a step
    purge_retained: np.ndarray  # exp(−duration/τ) of each purge
    trips_started: np.ndarray  # (n_days, n) trips started on the day
    drive_min: np.ndarray  # (n_days, n) minutes of the trips started on the day
    #: soak_table[k, k0]: weight (units of 2^-50 of the fleet) of the vehicles parked in step k
    #: whose soak began at step k0, after their last trip (k0 = 0: parked since the start).
    #: With spin-up days, k0 counts the steps of spin-up and run together (24·S + the run's):
    #: the soaks under way at the run's start begin in the spin-up.
    soak_table: np.ndarray
    soak_total: float = 0.0  # Σ of the chunk's weights in the table's units (exact)
    drove_weight: np.ndarray | None = None  # (n_days,) weight with a trip that day, same units
    #: moves-sample: the events of the spin-up days before day 1, on their own clock
    spin_up: StepEvents | None = None

    @property
    def trivial(self) -> bool:
        """Every vehicle parked throughout, no purge: the steppers run the parked path."""
        return self.purge_offsets[-1] == 0 and bool(self.parked.all())

    def purges_by_vehicle(self) -> list[dict[int, list[float]]]:
        """Each vehicle's purges by step, in trip order (the agents' own trip events)."""
        n = self.parked.shape[1]
        out: list[dict[int, list[float]]] = [{} for _ in range(n)]
        steps = np.repeat(np.arange(len(self.purge_offsets) - 1), np.diff(self.purge_offsets))
        for k, v, r in zip(steps.tolist(), self.purge_vehicle.tolist(),
                           self.purge_retained.tolist()):
            out[v].setdefault(k, []).append(r)
        return out


@numba.njit(cache=True, nogil=True)
def _day_of(hour):
    """floor(hour / 24) exactly: Python's float ``//`` gives the same but costs an fmod, which
    was most of the layout's time."""
    d = int(hour / 24.0)
    if d * 24.0 > hour:
        d -= 1
    elif (d + 1) * 24.0 <= hour:
        d += 1
    return d


@numba.njit(cache=True, nogil=True)
def _lay_out(trips, tau, weight_q, shape, out):
    """One pass over each vehicle's trips (in time order), by the rule of
    :func:`fleetsim.physics.trips.trip_step` (its retention from a table of whole minutes): mark
    the skipped steps, note each trip's purge step and retention, count the purges of each
    step, count the trips and minutes started on each day, and lay the vehicle's soaks in
    ``soak_change``.

    ``soak_change`` (n_steps + 1 rows) holds the soak table's changes along the steps: its
    cumulative sum down the rows is ``soak_table[k, k0]``, the weight of the vehicles parked in
    step k whose soak began at step k0. Each soak adds its weight where it starts and takes it
    off where it ends, and a skipped step inside it is taken off and put back, so the work per
    vehicle is per trip, not per step. The weights are integers (``SOAK_WEIGHT_SCALE``) and no
    partial sum reaches 2^53, so every sum is exact and the table is the one a step-by-step
    count gives. ``trips`` is the chunk's (offsets, start_h, end_h, duration_min), ``shape``
    (n_steps, n_days), ``out`` the (parked, purges_per_step, purge_step, retained,
    soak_change, started, minutes) to fill.
    """
    offsets, start_h, end_h, duration_min = trips
    n_steps, n_days = shape
    parked, purges_per_step, purge_step, retained, soak_change, started, minutes = out
    n = offsets.shape[0] - 1
    table = retention_table(tau, TABLE_MINUTES)
    for v in range(n):
        w = weight_q[v]
        soak = 0  # the first step of the vehicle's current soak
        k = 0  # steps before k are laid in the table
        for j in range(offsets[v], offsets[v + 1]):
            f, st, p = trip_steps(start_h[j], end_h[j])
            purge_step[j], retained[j] = p, tabled_retention(duration_min[j], tau, table)
            for s in range(min(f, n_steps), min(st, n_steps)):
                if parked[s, v]:
                    parked[s, v] = 0
                    if k <= s:  # inside the soak being laid: not parked after all
                        soak_change[s, soak] -= w
                        soak_change[s + 1, soak] += w
            d = min(_day_of(start_h[j]), n_days - 1)
            started[d, v] += 1.0
            minutes[d, v] += duration_min[j]
            end = min(p + 1, n_steps) if p >= 0 else 0
            if k < end:  # the soak runs to the purge step, inclusive
                soak_change[k, soak] += w
                soak_change[end, soak] -= w
                k = end
            if 0 <= p < n_steps:
                purges_per_step[p] += 1
                if p + 1 < n_steps:
                    soak = p + 1
        if k < n_steps:
            soak_change[k, soak] += w


@numba.njit(cache=True, nogil=True)
def _fill_purges(offsets, purge_step, retained, n_steps, purge_offsets, purge_vehicle,
                 purge_retained):
    """Purges listed step by step, vehicles in order, each vehicle's trips in time order."""
    cursor = purge_offsets[:-1].copy()
    n = offsets.shape[0] - 1
    for v in range(n):
        for j in range(offsets[v], offsets[v + 1]):
            p = purge_step[j]
            if 0 <= p < n_steps:
                purge_vehicle[cursor[p]] = v
                purge_retained[cursor[p]] = retained[j]
                cursor[p] += 1


def step_events(trips: Trips, n_steps: int, n_days: int, tau_min: float,
                weight: np.ndarray | None = None) -> StepEvents:
    """Lay a chunk's trips on the park steps (the rule: :mod:`fleetsim.physics.trips`).

    A sampled day's last trip may run past the run's end: it drives to the end, and its purge
    falls after the run.
    """
    n = trips.n_vehicles
    m = len(trips.start_h)
    parked = np.ones((n_steps, n), dtype=np.uint8)
    per_step = np.zeros(n_steps, dtype=np.int64)
    purge_step, retained = np.empty(m, dtype=np.int64), np.empty(m)
    soak_change = np.zeros((n_steps + 1, n_steps))
    started, minutes = np.zeros((n_days, n)), np.zeros((n_days, n))
    weight_q = np.round((weight if weight is not None else np.zeros(n)) * SOAK_WEIGHT_SCALE)
    _lay_out((trips.offsets, np.ascontiguousarray(trips.start_h, dtype=float),
              np.ascontiguousarray(trips.end_h, dtype=float),
              np.ascontiguousarray(trips.duration_min, dtype=float)), float(tau_min), weight_q,
             (n_steps, n_days), (parked, per_step, purge_step, retained, soak_change,
                                 started, minutes))
    soak_table = np.cumsum(soak_change[:-1], axis=0)
    purge_offsets = np.concatenate([[0], np.cumsum(per_step)]).astype(np.int64)
    # Not zeroed: _fill_purges writes every slot once (it counts the purges _lay_out counted).
    purge_vehicle = np.empty(purge_offsets[-1], dtype=np.int64)
    purge_retained = np.empty(purge_offsets[-1])
    _fill_purges(trips.offsets, purge_step, retained, n_steps, purge_offsets, purge_vehicle,
                 purge_retained)
    return StepEvents(parked, purge_offsets, purge_vehicle, purge_retained, started, minutes,
                      soak_table, float(weight_q.sum()), (started > 0) @ weight_q)


def chunk_events(scenario, trip_table: pd.DataFrame | None, chunk, timeline) -> StepEvents | None:
    """The chunk's activity on the timeline's park steps, or None without ``[activity]``."""
    activity = scenario.activity
    if activity is None:
        return None
    end = chunk.start + len(chunk)
    tau = activity.purge_time_constant_min
    if activity.source != "moves-sample":
        trips = table_trips(trip_table, chunk.group_index, chunk.start, end)
        return step_events(trips, timeline.n_steps, timeline.n_days, tau, chunk.weight)
    days = activity.spin_up_days
    moves = scenario.groups[chunk.group_index].moves
    trips = spin_up_and_run_trips(scenario.seed, chunk.group_index, chunk.start, end,
                                  timeline.n_days, activity.first_day, days,
                                  moves.source_type if moves is not None else 21)
    both = step_events(trips, 24 * days + timeline.n_steps, days + timeline.n_days, tau,
                       chunk.weight)
    if not days:
        return both
    spin_up, events = split_events(both, 24 * days, days)
    events.spin_up = spin_up
    return events


def split_events(both: StepEvents, steps: int, days: int) -> tuple[StepEvents, StepEvents]:
    """Events laid on the clock of spin-up and run together, cut into the spin-up's first
    ``steps`` steps (``days`` days) and the run's: what laying each part on its own clock
    gives, since no trip crosses the cut (:func:`spin_up_and_run_trips`) and the run's purges
    are those after it. The run keeps the table of soak starts of both (the soaks under way at
    the run's start began in the spin-up); the spin-up's is its own corner of it."""
    cut = both.purge_offsets[steps]

    def part(rows: slice, day_rows: slice, purges: slice, offsets, table) -> StepEvents:
        return StepEvents(both.parked[rows], offsets, both.purge_vehicle[purges],
                          both.purge_retained[purges], both.trips_started[day_rows],
                          both.drive_min[day_rows], table, both.soak_total,
                          both.drove_weight[day_rows])

    first = part(slice(None, steps), slice(None, days), slice(None, cut),
                 both.purge_offsets[:steps + 1], both.soak_table[:steps, :steps])
    then = part(slice(steps, None), slice(days, None), slice(cut, None),
                both.purge_offsets[steps:] - cut, both.soak_table[steps:])
    # The run's own copies, so that the spin-up's rows and purges are freed with it.
    for name in ("parked", "purge_vehicle", "purge_retained", "trips_started", "drive_min",
                 "soak_table"):
        setattr(then, name, getattr(then, name).copy())
    return first, then


def describe(scenario) -> str:
    """The activity source as ``vehicles.parquet`` records it."""
    activity = scenario.activity
    if activity is None:
        return "fleet-events"
    if activity.source:
        return f"{activity.source} (first day {activity.first_day})"
    return f"trips:{activity.trips.name}"
