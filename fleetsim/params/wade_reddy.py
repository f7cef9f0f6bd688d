"""Wade–Reddy tank vapor generation coefficients as MOVES uses them.

Source: EPA MOVES5 default database table ``TankVaporGenCoeffs`` (grams per gallon of headspace),
as quoted in fleetsim's docs/model.md §1; the equation is the DELTA report's Equation 1
(section III.a), after Reddy, SAE 892089.
"""

from __future__ import annotations

from typing import NamedTuple


class WadeReddyCoefficients(NamedTuple):
    """One row of TankVaporGenCoeffs: TVG [g/gal] = A·exp(B·RVP)·(exp(C·T2) − exp(C·T1))."""

    a: float
    b: float
    c: float


#: Keys are (ethanol blend, altitude).
TANK_VAPOR_GEN_COEFFS: dict[tuple[str, str], WadeReddyCoefficients] = {
    ("E0", "low"): WadeReddyCoefficients(0.00817, 0.2357, 0.0409),
    ("E0", "high"): WadeReddyCoefficients(0.00518, 0.2649, 0.0461),
    ("E10", "low"): WadeReddyCoefficients(0.00875, 0.2056, 0.0430),
    ("E10", "high"): WadeReddyCoefficients(0.00665, 0.2228, 0.0474),
}

#: Barometric pressures [inHg] at which MOVES' low and high altitude coefficients apply.
LOW_ALTITUDE_PRESSURE_INHG = 29.069
HIGH_ALTITUDE_PRESSURE_INHG = 24.087
ALTITUDE_PRESSURE_INHG = {"low": LOW_ALTITUDE_PRESSURE_INHG, "high": HIGH_ALTITUDE_PRESSURE_INHG}

#: MOVES treats any blend above E10 as E10; fleetsim warns above this share.
ETHANOL_WARN_PCT = 15.0
