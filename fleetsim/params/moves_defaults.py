"""MOVES5 default light-duty evaporative inputs (docs/model.md §5, from MOVES' cumTVVCoeffs)."""

BACKPURGE_FRACTION = 0.238
TANK_FILL_FRACTION = 0.4
TANK_GAL_2010_PLUS = 19.1
#: averageCanisterCapacity [g] by model-year range.
AVERAGE_CANISTER_CAPACITY_G = {"1978-1995": 72.8, "1999-2003": 122.9, "2010+": 137.5}
