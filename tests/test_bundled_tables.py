"""The MOVES tables the package ships are the project's source tables (``../shared/moves``).

The rest of the suite reads the shipped copies, so a bare clone passes; these checks run only
where the source copy lies beside the clone (the developers' machines and CI), and skip with a
reason elsewhere.
"""

from __future__ import annotations

import pandas as pd
import pytest

from .conftest import MOVES_DIR, SHARED_MOVES

needs_shared = pytest.mark.skipif(not SHARED_MOVES.is_dir(),
                                  reason=f"no source tables at {SHARED_MOVES} (a bare clone)")

UNCHANGED = ["cumtvvcoeffs.csv", "samplevehiclesoakingday.csv",
             "sourcetypeagedistribution.csv", "zonemonthhour.csv", "samplevehiclepopulation.csv",
             "samplevehiclesoakingdaybasis.csv"]


@needs_shared
@pytest.mark.parametrize("name", UNCHANGED)
def test_shipped_table_is_the_source_table(name):
    assert (MOVES_DIR / name).read_bytes() == (SHARED_MOVES / name).read_bytes()


@needs_shared
def test_shipped_cars_sample_days_are_the_source_tables():
    # fleetsim/moves/data/README.md: source type 21's vehicle-days unchanged (31's come from
    # another MOVES run's snapshot, with vehIDs of their own).
    shipped = pd.read_csv(MOVES_DIR / "samplevehicleday.csv")
    source = pd.read_csv(SHARED_MOVES / "samplevehicleday.csv")
    pd.testing.assert_frame_equal(shipped[shipped.sourceTypeID == 21].reset_index(drop=True),
                                  source)
    assert set(shipped.sourceTypeID) == {21, 31}
    assert not set(shipped.vehID[shipped.sourceTypeID == 31]) & set(source.vehID)


@needs_shared
def test_shipped_trips_are_the_rows_of_the_sample_days():
    # fleetsim/moves/data/README.md: every row (M markers, hourID and priorTripID included: MOVES'
    # soak weights read them) of the cars' vehicle-days in samplevehicleday, unchanged.
    source = pd.read_csv(SHARED_MOVES / "samplevehicletrip.csv")
    days = pd.read_csv(SHARED_MOVES / "samplevehicleday.csv")[["vehID", "dayID"]]
    keep = source.merge(days, on=["vehID", "dayID"])
    shipped = pd.read_csv(MOVES_DIR / "samplevehicletrip.csv").merge(days, on=["vehID", "dayID"])
    pd.testing.assert_frame_equal(
        shipped.sort_values(["vehID", "dayID", "tripID"]).reset_index(drop=True),
        keep.sort_values(["vehID", "dayID", "tripID"]).reset_index(drop=True),
        check_dtype=False)


def test_the_suite_reads_the_shipped_tables():
    for name in [*UNCHANGED, "samplevehicletrip.csv", "samplevehicleday.csv"]:
        assert (MOVES_DIR / name).is_file(), name
