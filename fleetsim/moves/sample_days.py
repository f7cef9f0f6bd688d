"""MOVES' sample vehicle-days (source type 21) and their soak chain, as arrays.

``fleetsim/moves/data/README.md`` says what the shipped tables keep; :mod:`fleetsim.activity`
lays these days on a run's vehicles.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from fleetsim.config import WEEKDAYS
from fleetsim.moves.tables import moves_table

MOVES_WEEKDAY, MOVES_WEEKEND = 5, 2  # MOVES dayID


def moves_day_id(first_day: str, day_index: np.ndarray) -> np.ndarray:
    """MOVES dayID (5 weekday, 2 weekend) of 0-based run days, day 0 being ``first_day``."""
    weekday = (WEEKDAYS.index(first_day) + np.asarray(day_index)) % 7
    return np.where(weekday >= 5, MOVES_WEEKEND, MOVES_WEEKDAY)


@dataclass(frozen=True)
class SampleDays:
    """MOVES' started sample vehicle-days of one dayID as CSR arrays of their trips [min]."""

    offsets: np.ndarray  # (n_days + 1,)
    start_min: np.ndarray
    duration_min: np.ndarray
    no_start_share: float  # F1: the share of sample vehicle-days with no trip


#: The source types whose own sample vehicle-days fleetsim ships (21 passenger cars, 31
#: passenger trucks); any other takes the cars' (MOVES has light commercial trucks' own, which
#: fleetsim does not ship yet).
SAMPLED_SOURCE_TYPES = (21, 31)


def sample_source_type(source_type: int | None) -> int:
    """The source type whose sample days a group of ``source_type`` drives."""
    return source_type if source_type in SAMPLED_SOURCE_TYPES else 21


def sample_tables(source_type: int = 21):
    """The source type's sample vehicle-days and their trips (markers included), as MOVES
    holds them (``fleetsim/moves/data/README.md``)."""
    days = moves_table("samplevehicleday.csv")
    days = days[days.sourceTypeID == sample_source_type(source_type)]
    trips = moves_table("samplevehicletrip.csv")
    trips = trips.merge(days[["vehID", "dayID"]], on=["vehID", "dayID"])
    return days, trips


@functools.lru_cache(maxsize=4)
def moves_sample(source_type: int = 21) -> dict[int, SampleDays]:
    """The source type's sample (:func:`sample_source_type`), by dayID."""
    days, trips = sample_tables(source_type)
    trips = trips[trips.tripType != "M"]  # a marker carries the day before's key-off only
    trips = trips.sort_values(["dayID", "vehID", "keyontime", "tripID"])
    out = {}
    for day_id, sample in days.groupby("dayID"):
        mine = trips[trips.dayID == day_id]
        started = mine.vehID.unique()
        counts = mine.groupby("vehID", sort=False).size().reindex(started).to_numpy()
        out[int(day_id)] = SampleDays(
            offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            start_min=mine.keyontime.to_numpy(dtype=float),
            duration_min=(mine.keyOffTime - mine.keyontime).to_numpy(dtype=float),
            no_start_share=1.0 - len(started) / len(sample))
    return out


@dataclass(frozen=True)
class SoakChain:
    """MOVES' soak shares of one day type as a daily Markov chain (shared/moves/README.md, "The
    soak chain"; docs/model.md §8). States: drove today, or parked exactly 1, 2, 3, 4, 5+ days.

    ``G(k) = F1·…·Fk`` is the share parked at least k whole days ending today; ``E_k = G(k) −
    G(k+1)`` (k = 1…4) and ``E_5+ = G(5)`` are MOVES' shares parked exactly k days. The chain
    whose stationary shares are those: a car that drove stays parked the next day with
    ``q = E_1 / (1 − F1)`` (not F1, the share of the whole fleet parked on a day); parked k days
    it stays with ``E_(k+1) / E_k`` (k = 1, 2, 3), and with F5 from 4 days on.
    """

    f: tuple[float, ...]  # F1 … F5
    e: tuple[float, ...]  # E_1 … E_4, E_5+
    q: float
    stay: tuple[float, ...]  # after 1, 2, 3, 4 and 5+ parked days

    def as_dict(self) -> dict:
        return {"F": list(self.f), "E": list(self.e), "q": self.q, "stay": list(self.stay)}


@functools.cache
def basis_f(day_id: int) -> tuple[float, ...]:
    """sampleVehicleSoakingDayBasis's F of soak days 2..5 for MOVES dayID ``day_id``."""
    table = moves_table("samplevehiclesoakingdaybasis.csv")
    return tuple(float(v) for v in table[table.dayID == day_id].set_index("soakDayID")["F"]
                 .loc[[2, 3, 4, 5]])


def filled_soak_f(f1: float, basis) -> tuple[float, ...]:
    """F1 … F5 as MOVES' calculator fills sampleVehicleSoakingDay (FillSampleVehicleSoaking):
    ``Fn = max(F(n − 1), basis Fn)`` for n = 2..5 from the sample's F1 (``basis``: F2..F5)."""
    f = [float(f1)]
    for b in basis:
        f.append(max(f[-1], float(b)))
    return tuple(f)


@functools.cache
def soak_chain(day_id: int, source_type: int = 21) -> SoakChain:
    """The chain of MOVES dayID ``day_id`` (5 weekday, 2 weekend), from its F values (once
    per process: every chunk's sampling asks).

    The F values of MOVES' sampleVehicleSoakingDay where it has the source type's (cars);
    else as MOVES' calculator fills that table (FillSampleVehicleSoaking): F1 the share of the
    source type's sample vehicle-days that never start, Fn = max(F(n − 1), the basis Fn of
    sampleVehicleSoakingDayBasis).
    """
    table = moves_table("samplevehiclesoakingday.csv")
    mine = table[(table.dayID == day_id) & (table.sourceTypeID == sample_source_type(
        source_type))]
    if len(mine):
        f = tuple(float(v) for v in mine.set_index("soakDayID")["F"].loc[[1, 2, 3, 4, 5]])
    else:
        f = filled_soak_f(moves_sample(source_type)[day_id].no_start_share, basis_f(day_id))
    g = np.cumprod(f)
    e = (*(float(g[k] - g[k + 1]) for k in range(4)), float(g[4]))
    q = e[0] / (1.0 - f[0])
    stay = (e[1] / e[0], e[2] / e[1], e[3] / e[2], f[4], f[4])
    return SoakChain(f, e, q, stay)
