"""Tier 1–3: SHED reconstruction by round trip through a synthetic vehicle (MODEL.md §7)."""

import json

import numpy as np
import pandas as pd
import pytest

from fleetsim.analysis.shed import reconstruct
from fleetsim.cli import main
from fleetsim.physics import canister
from fleetsim.physics.vapor import tank_vapor_generated

STEP_H = 1 / 6  # 10-minute SHED samples, as E77 reported


def synthetic_record(fraction, canister_g, backpurge, days=3, headspace=10.5, rvp=9.0):
    """A vehicle simulated with fleetsim's physics, sampled every 10 minutes."""
    t = np.arange(0, 24 * days + 1e-9, STEP_H)
    temp = 65 + 20 * (1 - np.cos(2 * np.pi * t / 24))  # 65..105 °F
    load, vented = 0.0, [0.0]
    for t_prev, t_now in zip(temp[:-1], temp[1:]):
        if t_now > t_prev:
            g = tank_vapor_generated(rvp, t_prev, t_now, headspace_gal=headspace)
            load, v = canister.warm(load, g, fraction * canister_g)
            vented.append(vented[-1] + float(v))
        else:
            load, _ = canister.cool(load, canister.backpurge_factor(backpurge, t_prev - t_now,
                                                                      40.0))
            vented.append(vented[-1])
    return pd.DataFrame({"time_h": t, "temp_f": temp, "breakthrough_g": vented})


@pytest.mark.parametrize("fraction", [0.35, 0.7, 1.0])
def test_round_trip_recovers_the_fraction(fraction):
    rec = synthetic_record(fraction, 150.0, backpurge=0.0, days=5)
    r = reconstruct(rec.time_h, rec.temp_f, rec.breakthrough_g, rvp_psi=9.0, headspace_gal=10.5,
                    canister_g=150.0)
    assert r.capacity_fraction == pytest.approx(fraction, abs=0.01)
    # The report's 2 % rule sits 2 % of capacity further along the slope-one line.
    assert r.fraction_2pct == pytest.approx(fraction + 0.02, abs=0.01)
    # Cooling steps are removed: the points' TVG is the warming TVG only.
    assert r.points.tvg_g.iloc[-1] == pytest.approx(
        5 * tank_vapor_generated(9.0, 65.0, 105.0, headspace_gal=10.5), rel=1e-9)


def test_backpurge_in_the_record_counts_as_capacity():
    plain = synthetic_record(0.5, 150.0, backpurge=0.0)
    purged = synthetic_record(0.5, 150.0, backpurge=0.35)
    kw = dict(rvp_psi=9.0, headspace_gal=10.5, canister_g=150.0)
    a = reconstruct(plain.time_h, plain.temp_f, plain.breakthrough_g, **kw)
    b = reconstruct(purged.time_h, purged.temp_f, purged.breakthrough_g, **kw)
    assert b.capacity_fraction > a.capacity_fraction + 0.05


def test_cli_writes_points_and_manifest(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the default folder is in the current folder
    rec = synthetic_record(0.6, 120.0, backpurge=0.0)
    path = tmp_path / "test7099.csv"
    rec.to_csv(path, index=False)
    assert main(["reconstruct", str(path), "--rvp-psi", "9", "--headspace-gal", "10.5",
                 "--canister-g", "120"]) == 0
    out = tmp_path / "test7099-tvg-tvv"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["capacity_fraction"] == pytest.approx(0.6, abs=0.01)
    points = pd.read_parquet(out / "shed_points.parquet")
    assert points.tvv_g.is_monotonic_increasing
    assert "capacity_fraction = 0.60" in capsys.readouterr().out
    assert main(["reconstruct", str(path), "--rvp-psi", "9", "--headspace-gal", "10.5",
                 "--canister-g", "120"]) == 2  # no overwrite without --force


def test_cli_bad_record(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("time_h,temp\n0,65\n")
    assert main(["reconstruct", str(path), "--rvp-psi", "9", "--headspace-gal", "10.5",
                 "--canister-g", "120"]) == 2
    assert "missing column 'temp_f'" in capsys.readouterr().err
    assert not (tmp_path / "bad-tvg-tvv").exists()


@pytest.mark.parametrize("option, value", [
    ("--headspace-gal", "0"), ("--headspace-gal", "-3"), ("--headspace-gal", "nan"),
    ("--canister-g", "0"), ("--canister-g", "-1"), ("--canister-g", "1e308"),
    ("--rvp-psi", "0"), ("--headspace-gal", "inf"),
])
def test_cli_refuses_sizes_the_scenario_refuses(tmp_path, capsys, option, value):
    rec = synthetic_record(0.6, 120.0, backpurge=0.0)
    path = tmp_path / "r.csv"
    rec.to_csv(path, index=False)
    args = {"--rvp-psi": "9", "--headspace-gal": "10.5", "--canister-g": "120", option: value}
    assert main(["reconstruct", str(path), *[x for kv in args.items() for x in kv]]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and option in err, err
    assert not (tmp_path / "r-tvg-tvv").exists()
