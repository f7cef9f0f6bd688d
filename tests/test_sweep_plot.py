"""The sweep's own figure draws what was swept (issue 34, "The sweep figure")."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from fleetsim import sweep_plot  # noqa: E402
from fleetsim.moves.tables import moves_table  # noqa: E402
from fleetsim.moves.weather import CODE_OF_FIPS  # noqa: E402

METHOD_COLUMNS = list(sweep_plot.METHODS)


def fleet(keys: dict, seed: int = 1) -> pd.DataFrame:
    """A sweep's fleet rows: every combination of ``keys``' values, each method a number."""
    index = pd.MultiIndex.from_product(list(keys.values()), names=list(keys))
    rows = index.to_frame(index=False)
    rng = np.random.default_rng(seed)
    for col in METHOD_COLUMNS:
        rows[col] = rng.uniform(0.5, 3.0, len(rows))
    rows.insert(0, "point", range(len(rows)))
    return rows


def test_the_tile_map_holds_every_state_zone_moves_ships_once():
    zones = moves_table("zonemonthhour.csv").zoneID.unique()
    states = {CODE_OF_FIPS[z // 10000] for z in zones if z % 10000 == 0}
    assert len(states) == 53
    assert set(sweep_plot.TILES) == states
    assert len(set(sweep_plot.TILES.values())) == 53  # no two on one tile


@pytest.mark.parametrize("column, label", [
    ("fuel__rvp_psi", "fuel RVP [psi]"),
    ("environment__diurnal__max_f", "environment diurnal max [°F]"),
    ("activity__purge_time_constant_min", "activity purge time constant [min]"),
    ("fuel__ethanol_pct", "fuel ethanol [%]"),
    ("groups__0__vehicles", "groups vehicles"),
])
def test_axis_labels_are_the_keys_names_with_units(column, label):
    assert sweep_plot.key_label(column) == label


def test_a_state_sweep_is_a_map_a_panel_a_method():
    rows = fleet({"environment__moves_zone__state": ["AZ", "MI", "TX"]})
    fig = sweep_plot._state_map(rows, "environment__moves_zone__state", [])
    maps = [ax for ax in fig.axes if ax.patches]
    assert [ax.get_title() for ax in maps] == list(sweep_plot.METHODS.values())
    for ax in maps:
        tiles = [p for p in ax.patches if isinstance(p, Rectangle)]
        assert len(tiles) == 53
        coloured = [p for p in tiles if p.get_facecolor()[:3] != matplotlib.colors.to_rgb(
            "#eeeeee")]
        assert len(coloured) == 3  # the states the sweep ran


def test_a_state_and_month_sweep_is_a_map_a_month():
    rows = fleet({"environment__moves_zone__state": ["AZ", "ME"],
                  "environment__moves_zone__month": [1, 7, 12]})
    fig = sweep_plot._state_map(rows, "environment__moves_zone__state",
                                ["environment__moves_zone__month"])
    assert [ax.get_title() for ax in fig.axes if ax.patches] == ["month 1", "month 7",
                                                                  "month 12"]
    # each tile that ran names MOVES' method against every vehicle, in per cent
    az = rows[(rows.environment__moves_zone__state == "AZ")
              & (rows.environment__moves_zone__month == 7)].iloc[0]
    pct = 100 * (az.aggregate_published_tvv_g - az.per_vehicle_tvv_g) / az.per_vehicle_tvv_g
    texts = [t.get_text() for t in fig.axes[1].texts]
    assert f"AZ\n{pct:+.0f}" in texts


def test_a_two_key_grid_is_a_heatmap_a_method():
    rows = fleet({"fuel__rvp_psi": [7.0, 9.0, 11.5], "environment__diurnal__max_f": [86, 96]})
    fig = sweep_plot._heatmaps(rows, ["fuel__rvp_psi", "environment__diurnal__max_f"])
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 4
    assert panels[0].images[0].get_array().shape == (2, 3)
    assert panels[0].get_xlabel() == "fuel RVP [psi]"
    assert panels[0].get_ylabel() == "environment diurnal max [°F]"


def test_categorical_points_are_not_joined():
    rows = fleet({"fuel__grade": ["summer", "winter", "e15"]})
    fig = sweep_plot._points(rows, ["fuel__grade"])
    lines = fig.axes[0].get_lines()
    assert len(lines) == 4 and all(line.get_linestyle() == "None" for line in lines)


def test_one_number_is_a_line_in_the_swept_order(tmp_path):
    rows = fleet({"fuel__rvp_psi": [11.5, 7.0, 9.0]})
    fig = sweep_plot._lines(rows, "fuel__rvp_psi")
    x = fig.axes[0].get_lines()[0].get_xdata()
    assert list(x) == [7.0, 9.0, 11.5]
    assert fig.axes[0].get_xlabel() == "fuel RVP [psi]"
    path = sweep_plot.plot_sweep(rows, ["fuel__rvp_psi"], tmp_path / "sweep.png")
    assert path.stat().st_size > 1000
