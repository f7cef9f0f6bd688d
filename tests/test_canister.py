"""Tier 1–2: the canister hour step (MODEL.md §3) and the report's Figures 3–8 story."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fleetsim.physics import canister
from fleetsim.physics.vapor import tank_vapor_generated

finite = st.floats(0, 500, allow_nan=False)


def test_warm_vents_only_past_capacity():
    load, tvv = canister.warm(np.array([10.0, 70.0]), np.array([20.0, 20.0]), 80.0)
    assert list(load) == [30.0, 80.0]
    assert list(tvv) == [0.0, 10.0]


def test_full_cooling_leg_removes_exactly_bp():
    # Two half legs compound to one full leg: (1 − bp)^(20/40) squared = 1 − bp.
    r = canister.backpurge_factor(0.35, 20.0, 40.0)
    load, purged1 = canister.cool(np.array([80.0]), r)
    load, purged2 = canister.cool(load, r)
    assert load[0] == pytest.approx(80.0 * 0.65)
    assert purged1[0] + purged2[0] == pytest.approx(80.0 * 0.35)


def test_drive_purge():
    load, purged = canister.drive_purge(np.array([50.0]), 0.9)
    assert load[0] == pytest.approx(5.0) and purged[0] == pytest.approx(45.0)


def test_report_figures_3_to_8_day_by_day():
    """One ideal vehicle, K = 80 g, E77 set-up (10.5 gal, RVP 10, 65->105 °F, bp 35 %).

    Independent arithmetic: TVG/day g = 53.46 g. Day 1: load g, no breakthrough (Fig. 3);
    cooling leaves 0.65 g (Fig. 4). Day 2: 0.65 g + g > 80, TVV = 0.65 g + g − 80 (Fig. 5);
    backpurge starts from the capacity 80, not from the total: 0.65·80 = 52 (Fig. 6, vented
    vapor is never recovered). Day 3: 52 + g − 80 vents (Fig. 7).
    """
    g = tank_vapor_generated(10.0, 65.0, 105.0, headspace_gal=10.5)
    hours = np.linspace(65, 105, 13)  # 12 warming hours, then 12 cooling
    profile = np.concatenate([hours, hours[::-1][1:]])
    load = np.zeros(1)
    vented, after_cooling = [], []
    for _day in range(3):
        day_tvv = 0.0
        for t_prev, t_now in zip(profile[:-1], profile[1:]):
            tvg = tank_vapor_generated(10.0, t_prev, t_now, headspace_gal=10.5)
            step = canister.hour_step(load, 80.0, tvg, t_prev, t_now, 0.35, 40.0)
            load, day_tvv = step.load_g, day_tvv + step.tvv_g[0]
        vented.append(day_tvv)
        after_cooling.append(load[0])
    assert vented[0] == 0.0
    assert after_cooling[0] == pytest.approx(0.65 * g)
    assert vented[1] == pytest.approx(0.65 * g + g - 80.0)
    assert after_cooling[1] == pytest.approx(0.65 * 80.0)
    assert vented[2] == pytest.approx(52.0 + g - 80.0)


@given(hnp.arrays(float, 20, elements=finite), hnp.arrays(float, 20, elements=finite),
       hnp.arrays(float, 20, elements=st.floats(0, 300)), st.floats(-40, 140),
       st.floats(-40, 140), hnp.arrays(float, 20, elements=st.floats(0, 1)))
def test_hour_step_mass_balance_and_bounds(load0, tvg, cap, t_prev, t_now, bp):
    load0 = np.minimum(load0, cap)  # a valid state starts inside its capacity
    step = canister.hour_step(load0, cap, tvg, t_prev, t_now, bp, 40.0)
    # Σ TVG = Σ TVV + backpurged + ΔL, exactly to rounding.
    np.testing.assert_allclose(step.tvg_g, step.tvv_g + step.backpurge_g + step.load_g - load0,
                               rtol=1e-12, atol=1e-9)
    assert np.all(step.tvv_g >= 0) and np.all(step.backpurge_g >= 0)
    assert np.all(step.load_g >= 0) and np.all(step.load_g <= cap + 1e-12)
