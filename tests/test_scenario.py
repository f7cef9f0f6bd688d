"""Tier 4: every malformed scenario gets one line naming the key, exit 2, no output folder."""

import subprocess
import sys
import textwrap

import pytest

from fleetsim import FleetsimInputError, load_scenario
from fleetsim.cli import main
from fleetsim.scenario import parse_scenario

from .conftest import SCENARIOS, scenario_text

GOOD_GROUP = textwrap.dedent("""
    [[groups]]
    name = "g"
    vehicles = 3
    tank_gal = 19.1
    canister_g = 120.0
    """)


def bad(text_change):
    old, new = text_change
    text = scenario_text(GOOD_GROUP)
    assert old in text, old
    return text.replace(old, new, 1)


CASES = [
    # (what to change, expected start of the message)
    (("seed = 7", "seed = 7\ncolour = 3"), "scenario.colour: unknown key"),
    (("seed = 7", "sede = 7"), "scenario.sede: unknown key (did you mean 'seed'?)"),
    (("rvp_psi = 10.0", "rvp_psi = 22.0"), "fuel.rvp_psi: must be a finite number in [4, 16]"),
    (("rvp_psi = 10.0", 'rvp_psi = "ten"'), "fuel.rvp_psi: must be a finite number"),
    (("rvp_psi = 10.0", "rvp_psi = nan"), "fuel.rvp_psi: must be a finite number"),
    (("rvp_psi = 10.0", "rvp_psi = inf"), "fuel.rvp_psi: must be a finite number"),
    (("canister_g = 120.0", "canister_g = -5"),
     "groups[0].canister_g: must be a finite number >= 0"),
    (("tank_gal = 19.1", "tank_gal = 19.1\nfill_fraction = 1.0"),
     "groups[0].fill_fraction: must be a finite number in [0, 1)"),
    (("canister_g = 120.0", "canister_g = 120.0\ncapacity_fraction = 2.5"),
     "groups[0].capacity_fraction: must be a finite number in [0, 2]"),
    (("max_f = 105.0", "max_f = 150.0"), "environment.diurnal.max_f: must be a finite number in"),
    (('shape = "sine"', 'shape = "square"'), "environment.diurnal.shape: must be one of"),
    (("backpurge_fraction = 0.35", "backpurge_fraction = 1.5"),
     "canister.backpurge_fraction: must be a finite number in [0, 1]"),
    (('engine = "vectorized"', 'engine = "gpu"'), "scenario.engine: must be one of"),
    (('name = "t"', 'name = "bad name!"'), "scenario.name: required, letters, digits"),
    (("vehicles = 3", "vehicles = 0"), "groups[0].vehicles: must be a whole number in [1"),
    (("vehicles = 3", "vehicles = 2.5"), "groups[0].vehicles: must be a whole number"),
    (("tank_gal = 19.1", 'tank_gal = { dist = "gamma", mean = 19.1 }'),
     "groups[0].tank_gal.dist: must be one of"),
    (("tank_gal = 19.1", 'tank_gal = { dist = "normal", mean = 19.1 }'),
     "groups[0].tank_gal.sd: required"),
    (("tank_gal = 19.1", 'tank_gal = { dist = "normal", mean = 19.1, sd = -1 }'),
     "groups[0].tank_gal.sd: must be a finite number >= 0"),
    (("tank_gal = 19.1", 'tank_gal = { dist = "empirical", values = [] }'),
     "groups[0].tank_gal.values: must be a non-empty list"),
    (("tank_gal = 19.1", ""), "groups[0].tank_gal: required without a table"),
    (("days = 3", "days = 0"), "scenario.days: must be a whole number in [1, 3650]"),
]


@pytest.mark.parametrize("change, message", CASES, ids=[c[1][:40] for c in CASES])
def test_bad_scenario_message(change, message, write_scenario):
    path = write_scenario(bad(change))
    with pytest.raises(FleetsimInputError) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith(message), text
    assert "\n" not in text


def test_empty_fleet(write_scenario):
    text = scenario_text(GOOD_GROUP).split("[[groups]]")[0]
    with pytest.raises(FleetsimInputError, match=r"^groups: the fleet is empty"):
        load_scenario(write_scenario(text))


def test_timeline_starting_with_a_drive(write_scenario):
    events = ('\n[[events]]\ntype = "drive"\npurge_fraction = 0.5\n'
              '[[events]]\ntype = "park"\nhours = 24\n')
    with pytest.raises(FleetsimInputError, match=r"^events\[0\].type: the timeline must start"):
        load_scenario(write_scenario(scenario_text(GOOD_GROUP, events=events)))


def test_ambient_length_must_be_whole_days(write_scenario):
    text = scenario_text(GOOD_GROUP, environment="ambient_f = [70.0, 80.0, 90.0]")
    with pytest.raises(FleetsimInputError, match=r"^environment.ambient_f: must be a list of 24"):
        load_scenario(write_scenario(text))


def test_not_toml(write_scenario):
    with pytest.raises(FleetsimInputError, match=r"^scenario: not valid TOML"):
        load_scenario(write_scenario("[scenario\nname="))


def test_missing_table_file(write_scenario):
    group = '[[groups]]\nname = "g"\ntable = "nowhere.csv"\n'
    with pytest.raises(FleetsimInputError, match=r"^groups\[0\].table: file not found"):
        load_scenario(write_scenario(scenario_text(group)))


@pytest.mark.parametrize("csv, message", [
    ("vehicle_id,canister_g,headspace_gal\n1,-4,10\n", "row 2 column canister_g: must be"),
    ("vehicle_id,canister_g,headspace_gal\n1,abc,10\n", "row 2 column canister_g: must be"),
    ("vehicle_id,weight,canister_g,headspace_gal\n1,-1,100,10\n",
     "row 2 column weight: must be a finite number >= 0, got '-1'"),
    ("vehicle_id,canister_g,colour\n1,100,red\n", "unknown column 'colour'"),
    ("vehicle_id,headspace_gal\n1,10\n", "needs a canister_g column"),
    ("vehicle_id,canister_g,headspace_gal\n", "has no vehicles"),
])
def test_malformed_vehicle_table(tmp_path, write_scenario, csv, message, capsys):
    (tmp_path / "fleet.csv").write_text(csv)
    group = '[[groups]]\nname = "g"\ntable = "fleet.csv"\n'
    path = write_scenario(scenario_text(group))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fleetsim: error: groups[0].table: fleet.csv: ") and message in err
    assert "\n" not in err
    assert not out.exists() and not list(tmp_path.glob(".out*"))


def test_cli_bad_input_exit_2_no_traceback_no_folder(tmp_path, write_scenario):
    path = write_scenario(bad(("rvp_psi = 10.0", "rvp_psi = 22.0")))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "fleetsim.cli", "run", str(path), "--out",
                           str(out)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("fleetsim: error: fuel.rvp_psi: must be a finite number in "
                                   "[4, 16], got 22")
    assert "Traceback" not in proc.stderr and not out.exists()


def test_validate_bundled_scenarios(capsys):
    for path in sorted(SCENARIOS.glob("*.toml")):
        assert main(["validate", str(path)]) == 0
        assert ": ok" in capsys.readouterr().out


def test_sampled_values_outside_physics_are_caught(write_scenario, tmp_path, capsys):
    group = GOOD_GROUP.replace("tank_gal = 19.1",
                               'tank_gal = { dist = "normal", mean = 2.0, sd = 5.0 }')
    path = write_scenario(scenario_text(group.replace("vehicles = 3", "vehicles = 500")))
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "groups[0].tank_gal: sampled values fall outside" in capsys.readouterr().err


def test_parquet_vehicle_table_runs_like_csv(tmp_path, write_scenario):
    import pandas as pd

    import fleetsim

    table = pd.DataFrame({"vehicle_id": [10, 11, 12], "weight": [1.0, 2.0, 1.0],
                          "tank_gal": [12.0, 19.1, 30.0], "fill_fraction": [0.4, 0.4, 0.2],
                          "canister_g": [60.0, 137.5, 200.0],
                          "capacity_fraction": [0.5, 1.0, 1.2]})
    table.to_parquet(tmp_path / "fleet.parquet")
    table.to_csv(tmp_path / "fleet.csv", index=False)
    results = []
    for name in ("fleet.parquet", "fleet.csv"):
        group = f'[[groups]]\nname = "g"\ntable = "{name}"\n'
        results.append(fleetsim.run(load_scenario(write_scenario(scenario_text(group),
                                                                 f"{name}.toml")),
                                    tmp_path / name.replace(".", "-"), figures=False))
    a, b = (r.vehicle_daily for r in results)
    pd.testing.assert_frame_equal(a, b)
    assert results[0].vehicles.weight.tolist() == [0.25, 0.5, 0.25]
    assert results[0].vehicles.headspace_gal.tolist() == pytest.approx([7.2, 11.46, 24.0])


@pytest.mark.parametrize("change, key, hint, listed", [
    (("[fuel]", "[activty]\nsource = \"moves-sample\"\n[fuel]"), "activty", "activity",
     ["activity", "groups", "analysis"]),
    (("canister_g = 80.0", "canister_g = 80.0\ntank_gall = 12.0"), "groups[0].tank_gall",
     "tank_gal", ["tank_gal", "moves_fleet", "published_curve", "vehicles"]),
    (("canister_g = 80.0", "canister_g = 80.0\nmoves_fleat = 3"), "groups[0].moves_fleat",
     "moves_fleet", ["tank_gal", "moves_fleet", "table"]),
    (("diurnal =", "moves_zonee = 1\ndiurnal ="), "environment.moves_zonee", "moves_zone",
     ["ambient_f", "altitude", "pressure_inhg"]),
])
def test_unknown_keys_get_the_hint_and_every_allowed_key(change, key, hint, listed):
    text = scenario_text()
    assert change[0] in text
    # The group has no tank_gal: the typo must be named, not the "tank_gal required" it causes.
    text = text.replace(*change).replace("headspace_gal = 10.5\n", "")
    with pytest.raises(FleetsimInputError) as err:
        parse_scenario(text)
    message = str(err.value)
    assert message.startswith(f"{key}: unknown key (did you mean {hint!r}?)"), message
    assert all(k in message.split("allowed here:")[1] for k in listed), message
