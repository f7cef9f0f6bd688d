"""model_years.png on every day or a chosen one (issue 34): ``fleetsim plot --model-year-day``
(last, the default; all; a day's number), with the bootstrap's bands as error bars."""

from __future__ import annotations

import numpy as np
import pytest

import fleetsim
from fleetsim import plot
from fleetsim.cli import main
from fleetsim.errors import FleetsimInputError
from fleetsim.scenario import parse_scenario

from .test_moves_fleet import fleet_text


@pytest.fixture(scope="module")
def banded_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("my") / "run"
    text = fleet_text(n=1200, days=3, extra="[analysis]\nbootstrap = 4\nfits = false\n")
    return fleetsim.run(parse_scenario(text), out, figures=True)


def test_the_days_it_draws():
    days = [3, 1, 2, 2]
    assert plot.model_year_days(days) == [3]
    assert plot.model_year_days(days, "all") == [1, 2, 3]
    assert plot.model_year_days(days, 2) == [2]
    for bad in (4, 0, "soon", True, 1.5):
        with pytest.raises(FleetsimInputError, match=r"^model_year_day \(--model-year-day\): "
                                                     r"last, all or a day of the run \(1–3\)"):
            plot.model_year_days(days, bad)


def _drawn(monkeypatch, comparison, day, tmp_path):
    figures = []
    monkeypatch.setattr(plot, "_save", lambda fig, path, **_: figures.append(fig))
    assert plot.plot_model_years(comparison, tmp_path / "m.png", day)
    fig, = figures
    return [ax for ax in fig.axes if ax.get_visible()]


def test_every_day_a_panel_with_its_bands(banded_run, monkeypatch, tmp_path):
    axes = _drawn(monkeypatch, banded_run.comparison, "all", tmp_path)
    assert [ax.get_title(loc="left").split(" on day ")[1][:1] for ax in axes] == ["1", "2", "3"]
    for ax in axes:
        assert "bars: 5–95 % bootstrap bands" in ax.get_title(loc="left")
        assert ax.containers  # error bars: the bootstrap's 5-95 % band of each model year
    assert len({ax.get_ylim() for ax in axes}) == 1  # one scale


def test_a_chosen_day_is_that_days_numbers(banded_run, monkeypatch, tmp_path):
    ax, = _drawn(monkeypatch, banded_run.comparison, 2, tmp_path)
    assert ax.get_title(loc="left").startswith("fleet: TVV by model year on day 2")
    c = banded_run.comparison
    mine = c[(c.day == 2) & c.group.str.contains("/MY")].copy()
    mine["year"] = mine.group.str.split("/MY").str[1].astype(int)
    want = mine.sort_values("year").per_vehicle_tvv_g.to_numpy()
    line = ax.containers[0].lines[0]  # every vehicle simulated, drawn first
    np.testing.assert_array_equal(line.get_xdata(), np.sort(mine.year.to_numpy()))
    np.testing.assert_allclose(line.get_ydata(), want, rtol=0, atol=0)


def test_fleetsim_plot_takes_the_option_and_a_bad_day_changes_nothing(banded_run, capsys):
    folder = banded_run.path
    assert main(["plot", str(folder), "--model-year-day", "all"]) == 0
    before = {p.name: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    capsys.readouterr()
    for bad, what in (("7", "the run (1–3), got 7"), ("soon", "the run (1, 2, …), got 'soon'")):
        assert main(["plot", str(folder), "--model-year-day", bad]) == 2
        err = capsys.readouterr().err.strip()
        assert err == ("fleetsim: error: model_year_day (--model-year-day): last, all or a day "
                       f"of {what}")
        assert {p.name: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before


def test_fleetsim_run_and_sweep_take_the_option(tmp_path, capsys):
    """The run draws model_years.png on the days asked for (every day: wider than the last
    day's one panel); a day beyond the scenario's is refused before anything runs."""
    import struct

    path = tmp_path / "s.toml"
    path.write_text(fleet_text(n=600, days=3, extra="[analysis]\nfits = false\n"))

    def width(folder):
        return struct.unpack(">II", (folder / "figures" / "model_years.png").read_bytes()[16:24])[0]

    assert main(["run", str(path), "--out", str(tmp_path / "last")]) == 0
    assert main(["run", str(path), "--out", str(tmp_path / "all"), "--model-year-day", "all"]) == 0
    assert width(tmp_path / "all") > 1.4 * width(tmp_path / "last")
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(tmp_path / "bad"), "--model-year-day", "4"]) == 2
    assert capsys.readouterr().err.strip() == (
        "fleetsim: error: model_year_day (--model-year-day): last, all or a day of the run "
        "(1–3), got 4")
    assert not (tmp_path / "bad").exists()
    with pytest.raises(FleetsimInputError, match="model_year_day"):
        fleetsim.run(parse_scenario(path.read_text()), tmp_path / "api", model_year_day=0)
