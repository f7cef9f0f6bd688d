"""The largest plausible vehicle sizes: past any real vehicle, they keep the arithmetic finite.

The largest truck tanks hold ~300 gal and canisters ~300 g; a 1e308 g canister is a typo, not a
vehicle. Scenarios, tables and ``fleetsim reconstruct`` refuse sizes outside (0, MAX].
"""

MAX_TANK_GAL = 1000.0
MAX_CANISTER_G = 10_000.0
