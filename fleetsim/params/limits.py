"""The largest plausible vehicle sizes: past any real vehicle, they keep the arithmetic finite.

The largest truck tanks hold ~300 gal and canisters ~300 g; a 1e308 g canister is a typo, not a
vehicle. Scenarios, tables and ``fleetsim reconstruct`` refuse sizes outside (0, MAX].
"""

from __future__ import annotations

import numpy as np

from fleetsim.errors import FleetsimInputError

MAX_TANK_GAL = 1000.0
MAX_CANISTER_G = 10_000.0
#: Physical ranges fleetsim accepts (scenarios/README.md "Validation"): RVP [psi], temperature
#: [°F], barometric pressure [inHg].
RVP_RANGE_PSI = (4.0, 16.0)
TEMP_RANGE_F = (-40.0, 140.0)
PRESSURE_RANGE_INHG = (15.0, 32.0)

#: A vehicle attribute's (low, high, low_open): the range every scenario value, table cell and
#: sampled value must lie in.
VEHICLE_ATTRIBUTES: dict[str, tuple[float | None, float | None, bool]] = {
    "tank_gal": (0.0, None, True),
    "fill_fraction": (0.0, 1.0, False),  # upper bound checked as open below
    "headspace_gal": (0.0, None, True),
    "canister_g": (0.0, None, False),  # 0: no canister (vents all its TVG)
    "capacity_fraction": (0.0, 2.0, False),
    "rvp_psi": (RVP_RANGE_PSI[0], RVP_RANGE_PSI[1], False),
    "ethanol_pct": (0.0, 100.0, False),
    "backpurge_fraction": (0.0, 1.0, False),
}
HIGH_OPEN = {"fill_fraction"}
#: Largest plausible value of the open-ended attributes, checked after the range above.
SANITY_MAX = {"tank_gal": MAX_TANK_GAL, "headspace_gal": MAX_TANK_GAL,
              "canister_g": MAX_CANISTER_G}


def check_plausible(key: str, values, name: str) -> None:
    """Refuse values past :data:`SANITY_MAX` (a typo like 1e308 g, not a vehicle)."""
    limit = SANITY_MAX.get(name)
    if limit is None:
        return
    arr = np.asarray(values, dtype=float)
    if np.any(arr > limit):
        raise FleetsimInputError(f"{key}: must be <= {limit:g} (no vehicle comes near it), "
                                 f"got {float(arr.max()):g}")


def attribute_bounds(name: str) -> dict:
    low, high, low_open = VEHICLE_ATTRIBUTES[name]
    return dict(low=low, high=high, low_open=low_open, high_open=name in HIGH_OPEN)
