"""The model's rules, each stated once in physics/, held to numbers worked out by hand here.

Every expected number below is computed in the comment beside it from docs/model.md §3 and §6
(the spec), not read from fleetsim: a change to a rule (its cap, its order, a sign) fails here
even where every engine, calling the same rule, would still agree with the others.
"""

from __future__ import annotations

import numpy as np
import pytest

from fleetsim.aggregate.average import moves_daily_x
from fleetsim.physics import average_vehicle, canister


@pytest.mark.parametrize("load, tvg, direct, cap, expect", [
    (10.0, 20.0, 0.0, 80.0, (30.0, 0.0)),     # 10 + 20 = 30 <= 80: all held
    (70.0, 20.0, 0.0, 80.0, (80.0, 10.0)),    # 90 > 80: L = 80, TVV = 90 − 80 = 10
    (70.0, 20.0, 5.0, 80.0, (80.0, 10.0)),    # 70 + 15 = 85: 5 over, plus 5 direct = 10
    (0.0, 20.0, 5.0, 80.0, (15.0, 5.0)),      # 15 loads; the leak's 5 goes straight out
    (80.0, 0.0, 0.0, 80.0, (80.0, 0.0)),      # full, no vapor: nothing vents
])
def test_a_warming_hour(load, tvg, direct, cap, expect):
    # docs/model.md §3: L ← L + g; v = max(0, L − f·K); L ← L − v (a leak's share k·g direct).
    assert canister.warmed(load, tvg, direct, cap) == pytest.approx(expect, abs=1e-12)


@pytest.mark.parametrize("load, share, expect", [
    (80.0, 0.35, (52.0, 28.0)),   # 80 · 0.35 = 28 purged, 52 left
    (50.0, 0.9, (5.0, 45.0)),     # a drive's 90 %: 45 drawn off
    (40.0, 0.0, (40.0, 0.0)),
])
def test_a_share_drawn_off(load, share, expect):
    # docs/model.md §3: L ← L·r (backpurge) and L ← L·(1 − purge_fraction) (drive).
    assert canister.drawn_off(load, share) == pytest.approx(expect, abs=1e-12)


def test_the_array_forms_are_the_rule_for_each_vehicle():
    load, tvv = canister.warm(np.array([10.0, 70.0]), np.array([20.0, 20.0]), 80.0)
    assert load.tolist() == [30.0, 80.0] and tvv.tolist() == [0.0, 10.0]
    load, purged = canister.cool(np.array([80.0]), np.array([0.65]))
    assert load == pytest.approx([52.0]) and purged == pytest.approx([28.0])
    load, purged = canister.drive_purge(np.array([50.0]), 0.9)
    assert load == pytest.approx([5.0]) and purged == pytest.approx([45.0])


@pytest.mark.parametrize("x, k_bar, expect", [
    (150.0, 137.5, (104.775, 32.725)),  # capped at 137.5: · 0.762 = 104.775, · 0.238 = 32.725
    (100.0, 137.5, (76.2, 23.8)),       # under the cap: 100 · 0.762, 100 · 0.238
])
def test_the_x_walk_caps_then_backpurges(x, k_bar, expect):
    # docs/model.md §6: X ← min(X, K̄)·r; bp = 0.238 (MOVES T1), r = 1 − bp = 0.762.
    assert average_vehicle.capped_purge(x, k_bar, 0.762, 0.238) == pytest.approx(expect)


def test_an_x_hour_under_fleetsim_convention():
    assert average_vehicle.x_hour(10.0, 1, 5.0, 1.0, 137.5) == pytest.approx((15.0, 5.0, 0.0))
    # Cooling past the cap: min(150, 137.5) · 0.9 = 123.75, 13.75 backpurged.
    assert average_vehicle.x_hour(150.0, -1, 5.0, 0.9, 137.5) == pytest.approx(
        (123.75, 0.0, 13.75))
    assert average_vehicle.x_hour(42.0, 0, 5.0, 0.9, 137.5) == pytest.approx((42.0, 0.0, 0.0))


def test_an_x_hour_under_moves_convention():
    window = np.array([0.0, 2.0, 5.0] + [9.0] * 21)  # cumulative TVG from the first hour
    assert average_vehicle.moves_x_hour(30.0, window, 0) == pytest.approx((30.0, 0.0))
    assert average_vehicle.moves_x_hour(30.0, window, 2) == pytest.approx((35.0, 3.0))


def test_moves_daily_recurrence_when_the_cap_binds():
    # X1 = 100; X2 = 0.762·min(100, 137.5) + 100 = 176.2; X3 = 0.762·137.5 + 100 = 204.775;
    # X4 = X3 (the cap holds the carried load at K̄ from day 3 on).
    assert moves_daily_x(100.0, 137.5, 0.238, 4) == pytest.approx(
        [100.0, 176.2, 204.775, 204.775])


def test_moves_worked_case_of_docs_model():
    # docs/model.md §6's worked case (MOVES T1 defaults, 72→96 °F, RVP 9, E10): X_n for days
    # 1–5 = 25.48, 44.90, 59.70, 70.98, 79.57 g, from TVG_day = 25.48 g (each rounded to 0.01,
    # so the recurrence from a rounded TVG_day agrees to 0.02).
    assert moves_daily_x(25.48, 137.5, 0.238, 5) == pytest.approx(
        [25.48, 44.90, 59.70, 70.98, 79.57], abs=0.02)


def test_moves_tail_factors_are_moves_numbers():
    # MOVES5 MultidayTankVaporVentingCalculator.sql: hours peak+1 … peak+4 take the peak hour's
    # TVV × 0.02, 0.01, 0.004, 0.0005 (shared/moves/README.md, docs/model.md §8).
    assert average_vehicle.TAIL_FACTORS == (0.02, 0.01, 0.004, 0.0005)
