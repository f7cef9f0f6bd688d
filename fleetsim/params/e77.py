"""The CRC E77 fleets of the DELTA report, Tables 1–5, with their provenance.

Tables 1–3 (section V.a) are the ideal DELTA inputs: model/test ID, weighting factor and canister
size [g] from EPA certification data, used with 10.5 gal headspace, 35 % backpurge, 65–105 °F and
RVP 10. Tables 4 and 5 (section V.c) are the measured breakthrough points of each test: the
breakthrough point [g] (TVG at which more than 2 % of the canister capacity had escaped), the rated
canister capacity [g] and their ratio, the "% of Rated Capacity" column, kept as printed (values
above 100 % stay: that vehicle held more than its rating).

A known inconsistency of the report, kept as printed: Table 2's "canister size" equals Table 5's
breakthrough point for 18 of its 23 tests, and Table 3's equals Table 4's for 7 of 15, so the
"ideal" runs on Tables 1–3 already carry most of the non-ideal capacity loss (fleetsim's
e77-ideal vents like e77-nonideal). The ideal model on the rated capacities of Tables 4–5
(scenarios/e77-ideal-rated.toml) is the comparison the report's conclusion (V.b–c) rests on.
"""

from __future__ import annotations

from typing import NamedTuple


class IdealInput(NamedTuple):
    model_id: int
    weight: float
    canister_g: float


class BreakthroughTest(NamedTuple):
    test_id: int
    vehicle_id: int
    rvp_psi: float
    breakthrough_g: float
    canister_g: float
    difference_g: float
    rated_capacity_pct: float

    @property
    def capacity_fraction(self) -> float:
        return self.rated_capacity_pct / 100.0


#: E77 set-up of the ideal DELTA runs (report V.a).
E77_HEADSPACE_GAL = 10.5
E77_BACKPURGE_FRACTION = 0.35
E77_RVP_PSI = 10.0
E77_TEMP_RANGE_F = (65.0, 105.0)

TABLE1_PRE_ENHANCED = tuple(IdealInput(*r) for r in [
    (6915, 0.1111, 41), (6919, 0.1111, 90), (6922, 0.1111, 90), (6925, 0.1111, 47),
    (6926, 0.1111, 57), (6927, 0.1111, 50), (6970, 0.1111, 68), (6973, 0.1111, 68),
    (6985, 0.1111, 75),
])

TABLE2_ENHANCED_TIER1 = tuple(IdealInput(*r) for r in [
    (7001, 0.0435, 20), (7006, 0.0435, 30), (7015, 0.0435, 153), (7033, 0.0435, 40),
    (7046, 0.0435, 82), (7088, 0.0435, 121), (7091, 0.0435, 142), (7131, 0.0435, 98),
    (7150, 0.0435, 49), (7461, 0.0435, 115), (7463, 0.0435, 100), (7476, 0.0435, 40),
    (7508, 0.0435, 121), (7551, 0.0435, 80), (7556, 0.0435, 163), (7562, 0.0435, 90),
    (7667, 0.0435, 50), (7672, 0.0435, 60), (7703, 0.0435, 100), (7713, 0.0435, 163),
    (7753, 0.0435, 80), (7794, 0.0435, 62), (7859, 0.0435, 40),
])

TABLE3_TIER2 = tuple(IdealInput(*r) for r in [
    (7059, 0.05556, 161), (7099, 0.05556, 172), (7130, 0.05556, 121), (7142, 0.05556, 153),
    (7170, 0.05556, 121), (7197, 0.05556, 172), (7229, 0.05556, 90), (7289, 0.05556, 153),
    (7252, 0.05556, 70), (7429, 0.05556, 200), (7462, 0.05556, 40), (7516, 0.05556, 203),
    (7531, 0.05556, 100), (7725, 0.05556, 60), (7803, 0.05556, 203), (7558, 0.05556, 40),
    (7696, 0.05556, 120), (7871, 0.05556, 120),
])

TABLE4_TIER2_BREAKTHROUGH = tuple(BreakthroughTest(*r) for r in [
    (7059, 212, 10, 161, 172, -11.05, 93.58), (7099, 212, 9, 135, 172, -37.05, 78.47),
    (7130, 211, 9, 132, 121, 11, 109.09), (7142, 215, 10, 171, 153, 17.55, 111.44),
    (7170, 211, 10, 90, 121, -30.9, 74.44), (7197, 212, 9, 139, 172, -33.05, 80.79),
    (7229, 215, 9, 90, 153, -63.45, 58.65), (7289, 215, 9, 136, 153, -17, 88.89),
    (7252, 211, 9, 70, 121, -50.9, 57.90), (7429, 213, 10, 200, 203, -2.74, 98.65),
    (7462, 210, 10, 40, 115, -75.32, 34.69), (7516, 213, 9, 222, 203, 19.26, 109.50),
    (7531, 210, 9, 100, 115, -15.32, 86.72), (7725, 210, 9, 60, 115, -55.32, 52.03),
    (7803, 213, 9, 237, 203, 34.26, 116.90),
])

TABLE5_TIER1_BREAKTHROUGH = tuple(BreakthroughTest(*r) for r in [
    (7001, 205, 10, 20, 107, -87.0, 18.70), (7006, 204, 10, 30, 121, -90.9, 24.81),
    (7015, 207, 10, 194, 153, 40.6, 126.43), (7033, 204, 9, 40, 121, -80.9, 33.09),
    (7046, 205, 9, 82, 107, -25.0, 76.67), (7088, 204, 9, 128, 121, 7.1, 105.87),
    (7091, 207, 9, 142, 153, -11.5, 92.54), (7131, 205, 9, 98, 107, -9.0, 91.63),
    (7150, 207, 9, 49, 153, -104.5, 31.93), (7461, 209, 10, 115, 121, -5.9, 95.12),
    (7463, 208, 10, 100, 163, -62.8, 61.44), (7476, 206, 10, 40, 112, -71.6, 35.84),
    (7508, 209, 9, 128, 121, 7.1, 105.87), (7551, 206, 9, 80, 112, -31.6, 71.68),
    (7556, 208, 9, 129, 163, -33.8, 79.26), (7562, 221, 10, 90, 153, -63.5, 58.65),
    (7667, 221, 9, 50, 153, -103.5, 32.58), (7672, 207, 10, 60, 153, -93.5, 39.10),
    (7703, 206, 9, 100, 112, -11.6, 89.61), (7713, 208, 9, 142, 163, -20.8, 87.25),
    (7753, 209, 9, 80, 121, -40.9, 66.17), (7794, 207, 10, 62, 153, -91.5, 40.40),
    (7859, 221, 9, 40, 153, -113.5, 26.07),
])

#: Average theoretical capacity K̄ [g] the report uses to convert each normalised curve back
#: (section VI.a: 152.8 g; VI.b: 134.6 g; VI.c: 72.8 g, MY 1978–1995 certification average).
AVERAGE_CAPACITY_G = {"tier2": 152.8, "tier1": 134.6, "pre-enhanced": 72.8}
