"""MOVES' in-tank gasoline: ``[fuel] tank_rvp = "moves"`` (AverageTankGasoline).

MOVES does not vent the market fuel's RVP: its TankFuelGenerator (TFG) computes the RVP of the
fuel in the tanks, weathered by the zone-month's temperatures and raised by commingling gasoline
with gasohol, and MultidayTankVaporVentingCalculator.sql's TVG takes that AverageTankGasoline
RVP. With ``tank_rvp = "moves"`` fleetsim does the same with the run's fuel (each formulation of a
``[moves]`` database's FuelSupply with its marketShare, or the scenario's one fuel at share 1) and
the run's ambient temperatures (ZoneMonthHour's of a MOVES zone). MOVES' steps, each stored in a
FLOAT (single precision) as MOVES' tables store them:

* per formulation: ``kGasoline = −7e-7·E³ + 2e-4·E² + 0.0024·E + 1``,
  ``kEthanol = 46.321·E^−0.8422`` (1000 without ethanol),
  ``gasPortionRVP = (RVP − kEthanol·E/100·2.3) / (kGasoline·(100 − E)/100)``;
* market-share means: ``linearAverageRVP``, ``tankAverageETOHVolume`` (Ē), ``averageGasPortionRVP``
  (G), and ``gasoholMarketShare``, the share of formulations with 4 <= E <= 20;
* ``noWeatheringReddyRVP = k̄Gasoline·(100 − Ē)/100·G + k̄Ethanol·Ē/100·2.3`` (k̄ at Ē);
* the zone's ``zoneEvapTemp``: ``(min + max)/2`` when max < 40 °F or max <= min, else
  ``−1.7474 + 1.029·min + 0.99202·(max − min) − 0.0025173·min·(max − min)``;
* ``ratioGasolineRVPLoss = max(0, (−2.4908 + 0.026196·T + 0.00076898·T·G)
  / (−0.0860 + 0.070592·G))``,
  ``weatheredGasPortionRVP = G·(1 − ratio·0.049)``, and ``weatheredReddyRVP`` as
  noWeatheringReddyRVP with it;
* ``commingledRVP = linearAverageRVP × (1.000, 1.016, 1.028, 1.035, 1.039, 1.040, 1.038, 1.034,
  1.027, 1.018, 1.000)`` for gasoholMarketShare below 0.1, 0.2, …, 1.0, and from 1.0;
* in-tank ``RVP = weatheredReddyRVP × commingledRVP / noWeatheringReddyRVP``, ethanol Ē.

References
----------
.. [1] EPA MOVES5, gov/epa/otaq/moves/master/implementation/ghg/TankFuelGenerator.java,
   calculateAverageTankGasoline (TFG-1a to TFG-3b).
"""

from __future__ import annotations

import numpy as np


def _stored(value) -> float:
    """A value as MOVES' FLOAT column holds it and MariaDB reads it back: single precision, then
    the shortest decimal that round-trips (MariaDB's FLOAT-to-DOUBLE conversion; a gasohol
    share of 0.55 + 0.15 compares as 0.7, not 0.69999999, in TFG-3a's thresholds)."""
    return float(str(np.float32(value)))

#: MOVES' RVP of ethanol [psi] and weathering constant (TFG step 100).
ETHANOL_RVP_PSI, WEATHERING_CONSTANT = 2.3, 0.049
#: gasoholMarketShare at or above each bound -> commingledRVP's factor (TFG-3a), highest first.
COMMINGLING = ((1.0, 1.000), (0.9, 1.018), (0.8, 1.027), (0.7, 1.034), (0.6, 1.038),
               (0.5, 1.040), (0.4, 1.039), (0.3, 1.035), (0.2, 1.028), (0.1, 1.016))


def _k_gasoline(ethanol):
    return (-7e-7) * ethanol ** 3 + 0.0002 * ethanol ** 2 + 0.0024 * ethanol + 1.0


def _k_ethanol(ethanol):
    return 46.321 * ethanol ** -0.8422 if ethanol > 0 else 1000.0


def zone_evap_temp_f(temperature_f) -> float:
    """Return MOVES' zoneEvapTemp [°F] of a zone-month's hourly temperatures (TFG-2a)."""
    t = np.array([_stored(v) for v in temperature_f])
    low, high = float(t.min()), float(t.max())
    if high < 40 or high - low <= 0:
        return _stored((low + high) / 2.0)
    span = high - low
    return _stored(-1.7474 + 1.029 * low + 0.99202 * span - 0.0025173 * low * span)


def average_tank_gasoline(formulations, temperature_f) -> tuple[float, float]:
    """Return MOVES' AverageTankGasoline (RVP [psi], ETOHVolume [vol %]) of a fuel supply.

    Parameters
    ----------
    formulations : sequence of (float, float, float)
        Each gasoline formulation's (RVP [psi], ETOHVolume [vol %], marketShare).
    temperature_f : array_like
        The zone-month's hourly temperatures [°F] (ZoneMonthHour).

    Returns
    -------
    (float, float)
        The in-tank RVP and ethanol volume MOVES' TVG uses (module docstring).
    """
    # FuelFormulation's RVP and ETOHVolume and FuelSupply's marketShare are FLOAT columns too.
    rows = [(_stored(r), _stored(e), _stored(s)) for r, e, s in formulations if float(s) > 0]
    share = sum(s for _, _, s in rows)
    k_of = {e: (_stored(_k_gasoline(e)), _stored(_k_ethanol(e))) for _, e, _ in rows}
    gas_rvp = [_stored((r - k_of[e][1] * e / 100.0 * ETHANOL_RVP_PSI)
                       / (k_of[e][0] * (100.0 - e) / 100.0)) for r, e, _ in rows]
    linear = _stored(sum(r * s for r, _, s in rows) / share)
    ethanol = _stored(sum(e * s for _, e, s in rows) / share)
    g = _stored(sum(p * s for p, (_, _, s) in zip(gas_rvp, rows)) / share)
    gasohol = _stored(sum(s for _, e, s in rows if 4 <= e <= 20))
    k_gas, k_eth = _stored(_k_gasoline(ethanol)), _stored(_k_ethanol(ethanol))

    def reddy(gas_portion):
        return _stored(k_gas * (100.0 - ethanol) / 100.0 * gas_portion
                       + k_eth * ethanol / 100.0 * ETHANOL_RVP_PSI)

    t = zone_evap_temp_f(temperature_f)
    ratio = _stored(max(0.0, (-2.4908 + 0.026196 * t + 0.00076898 * t * g)
                        / (-0.0860 + 0.070592 * g)))
    weathered = _stored(g * (1.0 - ratio * WEATHERING_CONSTANT))
    factor = next((f for bound, f in COMMINGLING if gasohol >= bound), 1.000)
    commingled = _stored(linear * factor)
    return _stored(reddy(weathered) * commingled / reddy(g)), ethanol
