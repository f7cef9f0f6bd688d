"""Tier 1: the report's tables as data (Tables 1–5) agree with the report's own figures."""

import numpy as np
import pytest

from fleetsim.params import e77


def test_table_sizes():
    assert len(e77.TABLE1_PRE_ENHANCED) == 9
    assert len(e77.TABLE2_ENHANCED_TIER1) == 23
    assert len(e77.TABLE3_TIER2) == 18
    assert len(e77.TABLE4_TIER2_BREAKTHROUGH) == 15  # "15 test/vehicle combinations"
    assert len(e77.TABLE5_TIER1_BREAKTHROUGH) == 23


def test_average_capacities_of_section_vi():
    # VI.a: 152.8 g for Tier 2; VI.b: 134.6 g for Enhanced/Tier 1 (means of the tests' ratings).
    assert np.mean([t.canister_g for t in e77.TABLE4_TIER2_BREAKTHROUGH]) == pytest.approx(152.8)
    assert np.mean([t.canister_g for t in e77.TABLE5_TIER1_BREAKTHROUGH]) == pytest.approx(
        134.6, abs=0.05)


def test_percent_column_is_breakthrough_over_capacity():
    for t in e77.TABLE4_TIER2_BREAKTHROUGH + e77.TABLE5_TIER1_BREAKTHROUGH:
        assert t.rated_capacity_pct == pytest.approx(100 * t.breakthrough_g / t.canister_g,
                                                     abs=0.6)


def test_counts_of_premature_breakthrough_quoted_in_section_vi():
    # VI.a: 10 of 15 Tier 2 tests broke through early; VI.b: 20 of 23 Enhanced/Tier 1 tests.
    # The report counts test 7429 (98.65 %) among the ideal ones: within the 2 % detection rule
    # of V.c, so "early" means below 98 % of the rating.
    assert sum(t.capacity_fraction < 0.98 for t in e77.TABLE4_TIER2_BREAKTHROUGH) == 10
    assert sum(t.capacity_fraction < 0.98 for t in e77.TABLE5_TIER1_BREAKTHROUGH) == 20


def test_average_tier1_fraction_is_72_percent():
    # V.c: "the average vehicle breakthrough occurring at 72% of ideal canister capacity".
    mean = np.mean([t.breakthrough_g / t.canister_g for t in e77.TABLE5_TIER1_BREAKTHROUGH
                    + e77.TABLE4_TIER2_BREAKTHROUGH])
    assert mean == pytest.approx(0.72, abs=0.02)


def test_weights_sum_to_one():
    for table in (e77.TABLE1_PRE_ENHANCED, e77.TABLE2_ENHANCED_TIER1, e77.TABLE3_TIER2):
        assert sum(r.weight for r in table) == pytest.approx(1.0, abs=0.002)
