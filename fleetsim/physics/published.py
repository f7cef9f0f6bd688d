"""Published rotated-hyperbola coefficient sets (docs/model.md §5), each named for its source."""

from __future__ import annotations

from fleetsim.physics.hyperbola import Hyperbola, HyperbolaBlend

DELTA_TIER2 = Hyperbola(-0.071, -1.20, 1.15, 3.12, 187, 20, name="delta-tier2",
                        source="DELTA report Table 6 (Tier 2 fleet)")
DELTA_ENHANCED_TIER1 = Hyperbola(-0.125, -1.34, 1.90, 2.70, 115, 23, name="delta-tier1",
                                 source="DELTA report Table 7 (Enhanced/Tier 1 fleet)")
DELTA_PRE_ENHANCED = Hyperbola(-0.25, -1.00, 1.25, 0.20, 85, 70, name="delta-pre-enhanced",
                               source="DELTA report Table 8 (pre-enhanced fleet)")

MOVES_T1 = Hyperbola(-0.071, -1.21, 1.15, 3.12, 187, 20, name="moves-t1",
                     source="MOVES5 default cumTVVCoeffs, model years 2004+")
MOVES_T2 = Hyperbola(*DELTA_ENHANCED_TIER1.coefficients, name="moves-t2",
                     source="MOVES5 default cumTVVCoeffs, model years 1999-2003 (= Table 7)")
MOVES_T0 = Hyperbola(*DELTA_PRE_ENHANCED.coefficients, name="moves-t0",
                     source="MOVES5 default cumTVVCoeffs, model years <= 1995 (= Table 8)")


def _phase_in(year: int, w_t0: float) -> HyperbolaBlend:
    return HyperbolaBlend(((w_t0, MOVES_T0), (round(1.0 - w_t0, 10), MOVES_T2)),
                          name=f"moves-{year}",
                          source=f"MOVES5 phase-in blend for model year {year}: "
                                 f"{w_t0:g}·T0 + {1 - w_t0:g}·T2")


MOVES_1996 = _phase_in(1996, 0.8)
MOVES_1997 = _phase_in(1997, 0.6)
MOVES_1998 = _phase_in(1998, 0.1)

#: Every published curve by the name a scenario uses for it.
PUBLISHED_CURVES: dict[str, Hyperbola | HyperbolaBlend] = {
    c.name: c
    for c in (DELTA_TIER2, DELTA_ENHANCED_TIER1, DELTA_PRE_ENHANCED, MOVES_T1, MOVES_T2, MOVES_T0,
              MOVES_1996, MOVES_1997, MOVES_1998)
}
