"""Tier 1: the rotated hyperbola and the published sets (MODEL.md §5)."""

import numpy as np
import pytest

from fleetsim import Hyperbola
from fleetsim.physics import published as sets


@pytest.mark.parametrize("curve, x, y", [
    (sets.MOVES_T1, 100.0, 5.2475), (sets.DELTA_PRE_ENHANCED, 50.0, 11.1396),
    (sets.DELTA_ENHANCED_TIER1, 200.0, 103.163), (sets.DELTA_TIER2, 150.0, 28.1662),
])
def test_reference_values(curve, x, y):
    assert curve(x) == pytest.approx(y, abs=5e-4)


def test_positive_root_written_out():
    # MOVES T1 at 100 g by hand: Bx+E = 66; disc = 66² − 4·1.15·(−710 + 312 + 20) = 6094.8.
    expected = (-66 + np.sqrt(6094.8)) / 2.3
    assert sets.MOVES_T1(100.0) == pytest.approx(expected, rel=1e-12)


def test_asymptotic_slopes_match_report():
    assert sets.DELTA_TIER2.slope == pytest.approx(1.10, abs=0.005)
    assert sets.DELTA_ENHANCED_TIER1.slope == pytest.approx(0.79, abs=0.005)
    # and the slope is the limit of y/x
    x = 1e7
    assert sets.DELTA_TIER2(x) / x == pytest.approx(sets.DELTA_TIER2.slope, rel=1e-4)


def test_clamped_at_zero_and_callable_on_arrays():
    y = sets.DELTA_TIER2(np.array([0.0, 10.0, 300.0]))
    assert y.shape == (3,) and np.all(y >= 0)
    assert sets.DELTA_TIER2(0.0) == pytest.approx(
        max(0.0, (-187 + np.sqrt(187 ** 2 - 4 * 1.15 * 20)) / 2.3))


def test_negative_discriminant_is_reported_and_treated_as_zero():
    h = Hyperbola(1.0, 0.0, 1.0, 0.0, 0.0, 1.0)  # x² + y² + 1 = 0: never real
    assert h.negative_discriminant(np.array([0.0, 5.0])).all()
    assert h(5.0) == 0.0


def test_moves_phase_in_blends():
    x = 120.0
    t0, t2 = sets.MOVES_T0(x), sets.MOVES_T2(x)
    assert sets.MOVES_1996(x) == pytest.approx(0.8 * t0 + 0.2 * t2)
    assert sets.MOVES_1997(x) == pytest.approx(0.6 * t0 + 0.4 * t2)
    assert sets.MOVES_1998(x) == pytest.approx(0.1 * t0 + 0.9 * t2)


def test_moves_aliases_are_the_report_tables():
    assert sets.MOVES_T2.coefficients == sets.DELTA_ENHANCED_TIER1.coefficients
    assert sets.MOVES_T0.coefficients == sets.DELTA_PRE_ENHANCED.coefficients


def test_bad_coefficients():
    with pytest.raises(ValueError, match="C must be non-zero"):
        Hyperbola(1, 1, 0, 1, 1, 1)
    with pytest.raises(ValueError, match="finite"):
        Hyperbola(1, float("nan"), 1, 1, 1, 1)
