"""MOVES' sample vehicle-days (source type 21) and their soak persistence, as arrays.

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


@functools.lru_cache(maxsize=1)
def moves_sample() -> dict[int, SampleDays]:
    """The bundled sample, by dayID (see ``fleetsim/moves/data/README.md``)."""
    days = moves_table("samplevehicleday.csv")
    trips = moves_table("samplevehicletrip.csv")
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


@functools.lru_cache(maxsize=1)
def soak_persistence() -> np.ndarray:
    """F of soak days 2..5 (stay parked after 1..4+ whole parked days), from MOVES' table."""
    table = moves_table("samplevehiclesoakingday.csv")
    weekday = table[table.dayID == MOVES_WEEKDAY].set_index("soakDayID")["F"]
    return weekday.loc[[2, 3, 4, 5]].to_numpy(dtype=float)
