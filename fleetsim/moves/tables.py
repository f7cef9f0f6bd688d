"""MOVES5's default tables that fleetsim ships (``fleetsim/moves/data``, its README says what
each holds and where it comes from): the one loader every MOVES module reads them through."""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

import pandas as pd

#: MOVES5's cumTVVCoeffs columns, in order (fleetsim/moves/data/cumtvvcoeffs.csv's header).
CUMTVVCOEFFS_COLUMNS = (
    "regClassID", "modelYearGroupID", "ageGroupID", "polProcessID", "tvvTermA", "tvvTermB",
    "tvvTermC", "tvvTermACV", "tvvTermBCV", "tvvTermCCV", "tvvTermAIM", "tvvTermBIM",
    "tvvTermCIM", "tvvTermAIMCV", "tvvTermBIMCV", "tvvTermCIMCV", "backPurgeFactor",
    "averageCanisterCapacity", "tvvEquation", "leakEquation", "leakFraction", "tankSize",
    "tankFillFraction", "leakFractionIM")

#: MOVES5's MOVESOutput columns, in order (database/CreateOutput.sql).
MOVESOUTPUT_COLUMNS = (
    "MOVESRunID", "iterationID", "yearID", "monthID", "dayID", "hourID", "stateID", "countyID",
    "zoneID", "linkID", "pollutantID", "processID", "sourceTypeID", "regClassID", "fuelTypeID",
    "fuelSubTypeID", "modelYearID", "roadTypeID", "SCC", "engTechID", "sectorID", "hpID",
    "emissionQuant", "emissionQuantMean", "emissionQuantSigma")


@functools.cache
def moves_table(name: str) -> pd.DataFrame:
    """A shipped MOVES table by file name (``"zonemonthhour.csv"``), read once per process.

    The frame is shared: callers must not change it.
    """
    folder = resources.files("fleetsim.moves") / "data"
    with resources.as_file(folder) as path:
        return pd.read_csv(Path(path) / name)
