"""MOVES' in-tank gasoline (issue 32, item 10): ``[fuel] tank_rvp = "moves"``.

The rule is held to an SQL of this file's own, MOVES5's TankFuelGenerator steps TFG-1a to TFG-3b
(its Java holds them as SQL text) on FLOAT columns as MOVES' tables have them, run in MariaDB;
no fleetsim code computes the reference.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import fleetsim
from fleetsim.cli import main
from fleetsim.moves.tank_fuel import average_tank_gasoline
from fleetsim.moves.weather import zone_weather
from fleetsim.scenario import parse_scenario

from .test_mariadb import db  # noqa: F401 - the throwaway MariaDB server

#: (fuel supply: (RVP, ETOHVolume, marketShare) rows, zone-month) cases: one E10, a splash of
#: E0 and E15 (commingling), a cold month (no weathering), and E0 alone.
CASES = [
    ([(9.0, 10.0, 1.0)], ("26161", 8)),
    ([(7.0, 10.0, 0.55), (7.8, 0.0, 0.30), (9.0, 15.0, 0.15)], ("AZ", 7)),
    ([(13.5, 10.0, 1.0)], ("MI", 1)),
    ([(10.0, 0.0, 1.0)], ("AZ", 7)),
]


def temperatures(zone) -> tuple[float, ...]:
    where, month = zone
    if where.isdigit():
        return zone_weather(county=where, month=month).temperature_f
    return zone_weather(state=where, month=month).temperature_f


def movess_tfg(db, supply, temperature_f) -> tuple[float, float]:  # noqa: F811
    """AverageTankGasoline (RVP, ETOHVolume) by MOVES' TFG SQL, its constants 2.3 and 0.049."""
    forms = ",".join(f"({i},{r!r},{e!r})" for i, (r, e, _) in enumerate(supply))
    shares = ",".join(f"({i},{s!r})" for i, (_, _, s) in enumerate(supply))
    temps = ",".join(f"({t!r})" for t in temperature_f)
    text = textwrap.dedent(f"""
    DROP DATABASE IF EXISTS tfg; CREATE DATABASE tfg; USE tfg;
    CREATE TABLE FuelFormulation (fuelFormulationID int, RVP float, ETOHVolume float);
    INSERT INTO FuelFormulation VALUES {forms};
    CREATE TABLE FuelSupply (fuelFormulationID int, marketShare float);
    INSERT INTO FuelSupply VALUES {shares};
    CREATE TABLE ZoneMonthHour (temperature float);
    INSERT INTO ZoneMonthHour VALUES {temps};
    CREATE TABLE U (fuelFormulationID int, kGasoline float, kEthanol float, gasPortionRVP float);
    INSERT INTO U (fuelFormulationID) SELECT fuelFormulationID FROM FuelSupply
      WHERE marketShare > 0;
    UPDATE U, FuelFormulation
      SET kGasoline=((-7e-7)*pow(ETOHVolume,3))+(0.0002*pow(ETOHVolume,2))+(0.0024*ETOHVolume)+1.0,
      kEthanol=(case when ETOHVolume>0 then (46.321*pow(ETOHVolume,-0.8422)) else 1000.0 end)
      WHERE FuelFormulation.fuelFormulationID=U.fuelFormulationID;
    UPDATE U, FuelFormulation
      SET gasPortionRVP=(RVP-kEthanol*ETOHVolume/100.0*2.3)/(kGasoline*(100.0-ETOHVolume)/100.0)
      WHERE FuelFormulation.fuelFormulationID=U.fuelFormulationID;
    CREATE TABLE A (linearAverageRVP float, tankAverageETOHVolume float,
      averageGasPortionRVP float, gasoholMarketShare float, averageKGasoline float,
      averageKEthanol float, noWeatheringReddyRVP float, commingledRVP float);
    INSERT INTO A (linearAverageRVP, tankAverageETOHVolume, averageGasPortionRVP)
      SELECT sum(RVP*marketShare)/sum(marketShare), sum(ETOHVolume*marketShare)/sum(marketShare),
      sum(gasPortionRVP*marketShare)/sum(marketShare)
      FROM FuelSupply INNER JOIN U USING (fuelFormulationID)
      INNER JOIN FuelFormulation USING (fuelFormulationID) WHERE marketShare > 0;
    UPDATE A SET gasoholMarketShare=(SELECT sum(marketShare) FROM FuelSupply
      INNER JOIN FuelFormulation USING (fuelFormulationID)
      WHERE marketShare > 0 AND ETOHVolume >= 4 AND ETOHVolume <= 20);
    UPDATE A SET averageKGasoline=((-7e-7)*pow(tankAverageETOHVolume,3))
      +(0.0002*pow(tankAverageETOHVolume,2))+(0.0024*tankAverageETOHVolume)+1,
      averageKEthanol=(case when tankAverageETOHVolume > 0
        then (46.321*pow(tankAverageETOHVolume,-0.8422)) else 1000.0 end);
    UPDATE A SET noWeatheringReddyRVP=averageKGasoline*(100.0-tankAverageETOHVolume)/100.0
      *averageGasPortionRVP+averageKEthanol*tankAverageETOHVolume/100.0*2.3;
    CREATE TABLE Z (zoneMin float, zoneMax float, zoneEvapTemp float);
    INSERT INTO Z (zoneMin, zoneMax) SELECT min(temperature), max(temperature)
      FROM ZoneMonthHour;
    UPDATE Z SET zoneEvapTemp = (case when ((zoneMax < 40) or (zoneMax-zoneMin <= 0))
      then (zoneMin+zoneMax)/2.0
      else -1.7474+1.029*zoneMin+0.99202*(zoneMax-zoneMin)-0.0025173*zoneMin*(zoneMax-zoneMin)
      end);
    CREATE TABLE ZF (ratioGasolineRVPLoss float, weatheredGasPortionRVP float,
      weatheredReddyRVP float);
    INSERT INTO ZF (ratioGasolineRVPLoss) SELECT greatest(0,
      (-2.4908+0.026196*zoneEvapTemp+0.00076898*zoneEvapTemp*averageGasPortionRVP)
      /(-0.0860+0.070592*averageGasPortionRVP)) FROM Z, A;
    UPDATE ZF, A SET weatheredGasPortionRVP=averageGasPortionRVP*(1.0-ratioGasolineRVPLoss*0.049);
    UPDATE ZF, A SET weatheredReddyRVP=averageKGasoline*(100.0-tankAverageETOHVolume)/100.0
      *weatheredGasPortionRVP+averageKEthanol*tankAverageETOHVolume/100.0*2.3;
    UPDATE A SET commingledRVP=linearAverageRVP*(case
      when gasoholMarketShare >= 1.0 then 1.000 when gasoholMarketShare >= 0.9 then 1.018
      when gasoholMarketShare >= 0.8 then 1.027 when gasoholMarketShare >= 0.7 then 1.034
      when gasoholMarketShare >= 0.6 then 1.038 when gasoholMarketShare >= 0.5 then 1.040
      when gasoholMarketShare >= 0.4 then 1.039 when gasoholMarketShare >= 0.3 then 1.035
      when gasoholMarketShare >= 0.2 then 1.028 when gasoholMarketShare >= 0.1 then 1.016
      else 1.000 end);
    CREATE TABLE AverageTankGasoline (ETOHVolume float, RVP float);
    INSERT INTO AverageTankGasoline SELECT tankAverageETOHVolume,
      (weatheredReddyRVP*commingledRVP)/noWeatheringReddyRVP FROM ZF, A;
    SELECT CAST(RVP AS DOUBLE), CAST(ETOHVolume AS DOUBLE) FROM AverageTankGasoline;
    """)
    (rvp, ethanol), = db.sql(text)
    return float(rvp), float(ethanol)


@pytest.mark.parametrize("supply, zone", CASES)
def test_in_tank_rvp_is_movess_tank_fuel_generator(db, supply, zone):  # noqa: F811
    t = temperatures(zone)
    theirs = movess_tfg(db, supply, t)
    ours = average_tank_gasoline(supply, t)
    assert ours[0] == pytest.approx(theirs[0], rel=1e-6)
    assert ours[1] == pytest.approx(theirs[1], rel=1e-6)


def test_weathering_lowers_and_commingling_raises_the_rvp():
    hot = temperatures(("AZ", 7))
    e10 = average_tank_gasoline([(7.0, 10.0, 1.0)], hot)[0]
    assert e10 < 7.0  # a hot month weathers E10 alone (gasohol share 1: no commingling)
    mixed = average_tank_gasoline([(7.0, 10.0, 0.5), (7.0, 0.0, 0.5)], hot)[0]
    # Half gasohol: MOVES' commingling factor 1.040 on the linear average, 7.0 psi.
    assert mixed > e10
    cold = average_tank_gasoline([(13.5, 10.0, 1.0)], temperatures(("MI", 1)))[0]
    assert cold == pytest.approx(13.5, rel=1e-6)  # below 40 °F nothing weathers


def scenario(tank_rvp: str | None) -> str:
    line = f'tank_rvp = "{tank_rvp}"' if tank_rvp is not None else ""
    return textwrap.dedent(f"""
        [scenario]
        name = "tank"
        days = 1
        [environment]
        moves_zone = {{ state = "AZ", month = 7 }}
        [fuel]
        rvp_psi = 7.0
        ethanol_pct = 10.0
        {line}
        [[groups]]
        name = "cars"
        moves_fleet = {{ source_type = 21, year = 2020 }}
        vehicles = 50
        """)


def test_a_run_vents_movess_in_tank_rvp(tmp_path):
    s = parse_scenario(scenario("moves"))
    want = average_tank_gasoline([(7.0, 10.0, 1.0)], temperatures(("AZ", 7)))
    assert (s.fuel.rvp_psi, s.fuel.ethanol_pct) == want
    assert s.fuel.market_rvp_psi == 7.0 and s.fuel.tank_rvp == "moves"
    r = fleetsim.run(s, tmp_path / "m", figures=False)
    np.testing.assert_array_equal(r.vehicles.rvp_psi.unique(), [want[0]])
    plain = parse_scenario(scenario(None))
    assert plain.fuel.rvp_psi == 7.0 and plain.fuel.market_rvp_psi is None


def test_an_unknown_tank_rvp_rule_is_one_keyed_line(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(scenario("weathered"))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fuel.tank_rvp" in err and "'scenario', 'moves'" in err, err


def test_an_in_tank_rvp_outside_the_vapor_equation_is_one_keyed_line(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(scenario("moves").replace("rvp_psi = 7.0", "rvp_psi = 4.0"))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    # AZ in July weathers 4.0 psi E10 below the 4 psi the vapor equation holds.
    assert err.count("\n") == 1 and "fuel.tank_rvp: MOVES' in-tank RVP of this fuel" in err, err
    assert 'tank_rvp = "scenario"' in err
