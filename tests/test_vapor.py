"""Tier 1–2: Wade–Reddy tank vapor generation against MODEL.md §1's reference values."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import fleetsim
from fleetsim import FleetsimInputError, tank_vapor_generated


def test_e0_low_altitude_reference_value():
    # MODEL.md §1: E0, RVP 10 psi, 65 -> 105 °F, 29.069 inHg: 5.0916 g/gal.
    assert tank_vapor_generated(10.0, 65.0, 105.0) == pytest.approx(5.0916, abs=5e-5)


def test_e77_setup_generates_53_46_g_per_diurnal():
    # Report V.a: 10.5 gal headspace -> 53.46 g per 65-105 °F diurnal (MODEL.md §1).
    assert tank_vapor_generated(10.0, 65.0, 105.0, headspace_gal=10.5) == pytest.approx(
        53.46, abs=5e-3)


def test_e10_reference_value_and_moves_tank():
    # MODEL.md §1: E10, RVP 9, 72 -> 96 °F: 2.2237 g/gal; 19.1 gal at 40 % fill: 25.48 g/day.
    assert tank_vapor_generated(9.0, 72.0, 96.0, ethanol_pct=10.0) == pytest.approx(
        2.2237, abs=5e-5)
    headspace = 19.1 * (1 - 0.4)
    assert tank_vapor_generated(9.0, 72.0, 96.0, headspace_gal=headspace,
                                ethanol_pct=10.0) == pytest.approx(25.48, abs=5e-3)


def test_equation_written_out():
    # Independent: 0.00817·e^(0.2357·10)·(e^(0.0409·105) − e^(0.0409·65)).
    expected = 0.00817 * math.exp(2.357) * (math.exp(0.0409 * 105) - math.exp(0.0409 * 65))
    assert tank_vapor_generated(10.0, 65.0, 105.0) == pytest.approx(expected, rel=1e-12)


def test_high_altitude_uses_high_coefficients_and_interpolates():
    high = 0.00518 * math.exp(0.2649 * 10) * (math.exp(0.0461 * 105) - math.exp(0.0461 * 65))
    low = 0.00817 * math.exp(0.2357 * 10) * (math.exp(0.0409 * 105) - math.exp(0.0409 * 65))
    assert tank_vapor_generated(10, 65, 105, pressure_inhg=24.087) == pytest.approx(high)
    mid = (29.069 + 24.087) / 2
    assert tank_vapor_generated(10, 65, 105, pressure_inhg=mid) == pytest.approx((low + high) / 2)


def test_ethanol_blend_is_linear_and_capped_at_e10():
    e0 = tank_vapor_generated(9.0, 72.0, 96.0)
    e10 = tank_vapor_generated(9.0, 72.0, 96.0, ethanol_pct=10.0)
    assert tank_vapor_generated(9.0, 72.0, 96.0, ethanol_pct=5.0) == pytest.approx((e0 + e10) / 2)
    assert tank_vapor_generated(9.0, 72.0, 96.0, ethanol_pct=12.0) == pytest.approx(e10)
    with pytest.warns(UserWarning, match="E10"):
        assert tank_vapor_generated(9.0, 72.0, 96.0, ethanol_pct=20.0) == pytest.approx(e10)


def test_no_vapor_when_cooling_or_flat():
    assert tank_vapor_generated(10.0, 105.0, 65.0) == 0.0
    assert tank_vapor_generated(10.0, 80.0, 80.0) == 0.0


def test_broadcasts_over_arrays():
    out = tank_vapor_generated(np.array([9.0, 10.0])[:, None], 65.0, np.array([80.0, 105.0]))
    assert out.shape == (2, 2)
    assert out[1, 1] == pytest.approx(5.0916, abs=5e-5)


@pytest.mark.parametrize("kwargs, name", [
    (dict(rvp_psi=3.0), "rvp_psi"), (dict(rvp_psi=17.0), "rvp_psi"),
    (dict(rvp_psi=float("nan")), "rvp_psi"), (dict(headspace_gal=-1.0), "headspace_gal"),
    (dict(t_end_f=200.0), "t_end_f"), (dict(pressure_inhg=5.0), "pressure_inhg"),
    (dict(ethanol_pct=-1.0), "ethanol_pct"),
])
def test_bad_arguments_name_the_argument_and_range(kwargs, name):
    args = dict(rvp_psi=10.0, t_start_f=65.0, t_end_f=105.0) | kwargs
    with pytest.raises(ValueError, match=rf"^{name}: must be a finite number") as info:
        fleetsim.tank_vapor_generated(args.pop("rvp_psi"), args.pop("t_start_f"),
                                      args.pop("t_end_f"), **args)
    assert isinstance(info.value, FleetsimInputError)


temps = st.floats(-40, 140)


@given(st.floats(4, 16), st.lists(temps, min_size=2, max_size=30).map(sorted))
def test_hourly_increments_telescope(rvp, rise):
    # Summing TVG over the hours of a monotonic rise equals TVG over the whole rise (§1).
    steps = sum(tank_vapor_generated(rvp, a, b) for a, b in zip(rise[:-1], rise[1:]))
    assert steps == pytest.approx(tank_vapor_generated(rvp, rise[0], rise[-1]), rel=1e-9,
                                  abs=1e-12)


@given(st.floats(4, 15.9), st.floats(0.01, 0.1), temps, st.floats(0.5, 30),
       st.floats(0, 10), st.floats(24.087, 29.069))
def test_monotone_in_rvp_and_rise(rvp, d_rvp, t0, rise, ethanol, pressure):
    t1 = min(140.0, t0 + rise)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = tank_vapor_generated(rvp, t0, t1, ethanol_pct=ethanol, pressure_inhg=pressure)
        more_rvp = tank_vapor_generated(rvp + d_rvp, t0, t1, ethanol_pct=ethanol,
                                        pressure_inhg=pressure)
        hotter = tank_vapor_generated(rvp, t0, min(140.0, t1 + 1.0), ethanol_pct=ethanol,
                                      pressure_inhg=pressure)
    assert base >= 0
    assert more_rvp >= base
    assert hotter >= base
