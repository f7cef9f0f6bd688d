"""Tier 1: MOVES' cold-soak tank temperature recurrence (MODEL.md §2)."""

import numpy as np
import pytest

from fleetsim.physics.tank_temperature import ambient, moves_cold_soak


def test_cold_soak_worked_by_hand():
    # Ambient 60, 70, 80 °F. Quarter hours: 60, 62.5, 65, 67.5 | 70, 72.5, 75, 77.5 | 80 x4.
    # T0 = 60; T1 = 60 + 1.4(60 − 60) = 60; T2 = 60 + 1.4(62.5 − 60) = 63.5;
    # T3 = 63.5 + 1.4(65 − 63.5) = 65.6; T4 = 65.6 + 1.4(67.5 − 65.6) = 68.26;
    # T5 = 70.696; T6 = 73.2216; T7 = 75.71136; T8 = 78.215456. Hourly = T0, T4, T8.
    assert moves_cold_soak([60.0, 70.0, 80.0]) == pytest.approx([60.0, 68.26, 78.215456])


def test_constant_ambient_stays_constant():
    assert np.all(moves_cold_soak(np.full(48, 75.0)) == 75.0)


def test_ambient_model_is_identity_and_validates():
    assert list(ambient([65.0, 70.0])) == [65.0, 70.0]
    with pytest.raises(ValueError, match="ambient_f"):
        ambient([65.0, 200.0])
