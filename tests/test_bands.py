"""Bootstrap bands that hold their estimate (issue 21): the estimate and every resample go
through one function (the aggregate's average vehicle per soak start under per-vehicle
activity, MOVES' leak blend for its model years), and a MOVES fleet's and the whole fleet's
rows get bands from the same resamples of every group."""

from __future__ import annotations

import numpy as np
import pytest

import fleetsim
from fleetsim.analysis.comparison import BAND_METHODS, METHOD_COLUMNS
from fleetsim.scenario import parse_scenario

from .test_moves_fleet import fleet_text

EXTRA = '[activity]\nsource = "moves-sample"\n[analysis]\nbootstrap = 12\n'


@pytest.fixture(scope="module")
def banded(tmp_path_factory):
    text = fleet_text(n=1500, days=3, env='moves_zone = { state = "AZ", month = 7 }',
                      extra=EXTRA)
    text = text.replace('[fuel]', '[aggregate]\nconvention = "moves"\n[fuel]')
    return fleetsim.run(parse_scenario(text), tmp_path_factory.mktemp("b") / "run",
                        figures=False)


def test_every_band_holds_its_estimate(banded):
    c = banded.comparison
    checked = 0
    for method in BAND_METHODS:
        stem = METHOD_COLUMNS[method]
        est, lo, hi = (c[f"{stem}_tvv_g"], c[f"{stem}_tvv_p05_g"], c[f"{stem}_tvv_p95_g"])
        has = lo.notna()
        tol = 1e-9 * np.maximum(1.0, est[has].abs())
        bad = c[has][(est[has] < lo[has] - tol) | (est[has] > hi[has] + tol)]
        assert bad.empty, (method, bad[["group", "day", f"{stem}_tvv_g",
                                        f"{stem}_tvv_p05_g", f"{stem}_tvv_p95_g"]])
        checked += int(has.sum())
    assert checked > 100


def test_the_fleets_own_rows_have_bands(banded):
    c = banded.comparison
    for group in ("fleet", "(all)"):
        rows = c[c.group == group]
        assert len(rows) == 3
        for stem in ("per_vehicle", "aggregate", "aggregate_fit"):
            assert rows[f"{stem}_tvv_p05_g"].notna().all(), (group, stem)
            assert (rows[f"{stem}_tvv_p05_g"] <= rows[f"{stem}_tvv_p95_g"]).all()


def test_whole_fleet_rows_are_the_weighted_combination_of_the_groups(banded):
    """Issue 22: (all) = Σ share × group row, shares the groups' weights over their total."""
    c, groups = banded.comparison, banded.scenario.groups
    total = sum(g.weight for g in groups)
    mine = c[c.group.isin([g.name for g in groups])]
    share = mine.group.map({g.name: g.weight / total for g in groups})
    whole = c[c.group == "(all)"].set_index("day")
    for col in ("per_vehicle_tvv_g", "aggregate_tvv_g", "aggregate_fit_tvv_g"):
        want = (mine[col] * share).groupby(mine.day).sum()
        np.testing.assert_allclose(whole[col].to_numpy(), want.to_numpy(), rtol=1e-12)
    hourly = banded.fleet_hourly
    pv = hourly[hourly.method == "per-vehicle"]
    h_mine = pv[pv.group.isin([g.name for g in groups])]
    h_share = h_mine.group.map({g.name: g.weight / total for g in groups})
    want = (h_mine.tvv_g * h_share).groupby(h_mine.hour).sum()
    got = pv[pv.group == "(all)"].set_index("hour").tvv_g
    np.testing.assert_allclose(got.loc[want.index].to_numpy(), want.to_numpy(), rtol=1e-12)
