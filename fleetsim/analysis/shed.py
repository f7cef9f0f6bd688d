"""Measured SHED records as TVG–TVV points (report V.b, Appendix B; V.c; docs/model.md §7).

A record is a time series of temperature and cumulative canister breakthrough. TVG is computed
for every step with the Wade–Reddy equation; the cooling steps are dropped and the warming steps
closed up, and cumulative TVG is paired with cumulative breakthrough. The breakthrough point is
the TVG at which more than 2 % of the canister's capacity has escaped (report V.c); the report's
real-world fraction is breakthrough point / rated capacity. fleetsim also reports the venting
onset, the breakthrough point less the 2 % already vented (venting runs at slope one once it has
started), and its fraction, which is what the simulator's ``capacity_fraction`` means.
Both include any vapor the canister backpurged during the record's cooling periods, as the
report's reconstruction does.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from fleetsim.errors import FleetsimInputError, check_range
from fleetsim.params.limits import MAX_CANISTER_G, MAX_TANK_GAL
from fleetsim.physics.vapor import PRESSURE_RANGE_INHG, RVP_RANGE_PSI, tank_vapor_generated

BREAKTHROUGH_SHARE = 0.02
RECORD_COLUMNS = ("time_h", "temp_f", "breakthrough_g")


@dataclass(frozen=True)
class ShedResult:
    """A SHED record's TVG–TVV points [g], breakthrough point and onset (report V.b–c)."""

    points: pd.DataFrame  # tvg_g, tvv_g (warming steps only, gaps closed)
    canister_g: float
    breakthrough_point_g: float  # NaN if the record never passes 2 % of capacity
    onset_g: float
    path: Path | None = None

    @property
    def fraction_2pct(self) -> float:
        """Breakthrough point / rated capacity, as the report's Tables 4 and 5."""
        return self.breakthrough_point_g / self.canister_g

    @property
    def capacity_fraction(self) -> float:
        """Venting onset / rated capacity (fleetsim's ``capacity_fraction``)."""
        return self.onset_g / self.canister_g

    def describe(self) -> str:
        """Return what ``fleetsim reconstruct`` prints, each line at most 100 columns."""
        import textwrap

        return "\n".join(textwrap.fill(line, 100, break_long_words=False,
                                        break_on_hyphens=False)
                          for line in self._describe().splitlines())

    def _describe(self) -> str:
        where = f"\nWrote {self.path}" if self.path else ""
        if np.isnan(self.breakthrough_point_g):
            return (f"{len(self.points)} TVG–TVV points; breakthrough never passed 2 % of "
                    f"{self.canister_g:g} g{where}")
        return (f"{len(self.points)} TVG–TVV points (warming steps)\n"
                f"breakthrough point (2 % rule): {self.breakthrough_point_g:.1f} g TVG = "
                f"{100 * self.fraction_2pct:.2f} % of rated capacity {self.canister_g:g} g\n"
                f"venting onset: {self.onset_g:.1f} g TVG, capacity_fraction = "
                f"{self.capacity_fraction:.4f} (the onset / rated capacity: what a scenario's "
                f"capacity_fraction means; the report's tables print the 2 % fraction "
                f"{self.fraction_2pct:.4f}){where}")


def reconstruct(time_h, temp_f, breakthrough_g, *, rvp_psi: float, headspace_gal: float,
                canister_g: float, ethanol_pct: float = 0.0,
                pressure_inhg: float = 29.069) -> ShedResult:
    """Turn a SHED record into TVG–TVV points and its breakthrough point.

    Parameters
    ----------
    time_h : array_like
        Time of each sample [h], increasing.
    temp_f : array_like
        Fuel/SHED temperature at each sample [°F].
    breakthrough_g : array_like
        Cumulative canister breakthrough at each sample [g].
    rvp_psi, headspace_gal, canister_g, ethanol_pct, pressure_inhg
        The test's fuel, tank headspace [gal], rated canister capacity [g] and pressure [inHg].

    Returns
    -------
    ShedResult

    References
    ----------
    .. [1] DELTA report, sections V.b (Figures 13–14), V.c and Appendix B.
    """
    t = check_range("time_h", time_h)
    temp = check_range("temp_f", temp_f, low=-40.0, high=140.0)
    b = check_range("breakthrough_g", breakthrough_g, low=0.0)
    check_range("canister_g (--canister-g)", canister_g, low=0.0, low_open=True,
                high=MAX_CANISTER_G)
    check_range("headspace_gal (--headspace-gal)", headspace_gal, low=0.0, low_open=True,
                high=MAX_TANK_GAL)
    check_range("rvp_psi (--rvp-psi)", rvp_psi, low=RVP_RANGE_PSI[0], high=RVP_RANGE_PSI[1])
    check_range("ethanol_pct (--ethanol-pct)", ethanol_pct, low=0.0, high=100.0)
    check_range("pressure_inhg (--pressure-inhg)", pressure_inhg, low=PRESSURE_RANGE_INHG[0],
                high=PRESSURE_RANGE_INHG[1])
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        row = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1 if len(t) >= 2 else 0
        raise FleetsimInputError(f"time_h: must increase from row to row (at least 2 rows); "
                                 f"record row {row + 2} does not")
    falls = np.flatnonzero(np.diff(b) < 0)
    if len(falls):
        i = int(falls[0]) + 1
        raise FleetsimInputError(f"breakthrough_g: is cumulative, so it must not decrease; "
                                 f"record row {i + 2} has {b[i]:g} g after {b[i - 1]:g} g")
    tvg = tank_vapor_generated(rvp_psi, temp[:-1], temp[1:], headspace_gal=headspace_gal,
                               ethanol_pct=ethanol_pct, pressure_inhg=pressure_inhg)
    warming = temp[1:] > temp[:-1]
    x = np.concatenate([[0.0], np.cumsum(tvg[warming])])
    y = np.concatenate([[0.0], np.cumsum(np.diff(b)[warming])])
    threshold = BREAKTHROUGH_SHARE * canister_g
    above = np.flatnonzero(y > threshold)
    if len(above) == 0:
        point = onset = float("nan")
    else:
        i = above[0]  # the crossing lies between points i - 1 and i: interpolate linearly
        share = (threshold - y[i - 1]) / (y[i] - y[i - 1])
        point = float(x[i - 1] + share * (x[i] - x[i - 1]))
        onset = point - threshold
    points = pd.DataFrame({"tvg_g": x, "tvv_g": y})
    return ShedResult(points, float(canister_g), point, onset)
