"""MOVES' final weighting (TVV-8, TVV-9): a run's rows of MOVES' movesOutput.

``moves_output.parquet`` holds, for each model year of a MOVES fleet that gives a population,
each method, MOVES dayID and hourID, regClass and fuel type, the grams MOVES writes to
``MOVESOutput.emissionQuant`` for pollutant 1 (total hydrocarbons) and process 12 (evap fuel
vapor venting), so a modeller sets fleetsim's rows beside their MOVES run's (docs/conventions.md,
"MOVES' final weighting"). Two rules, one per kind of number a method gives:

* **MOVES' HourlyTVV** (the aggregate methods under ``convention = "moves"`` with MOVES' soak
  weights, where the method's hourly TVV is MOVES' HourlyTVV, per cold-soaking vehicle-hour):
  MOVES' TVV-8 and TVV-9, ``emissionQuant = sourceBinActivityFraction × hourlyTVV ×
  sourceHours × opModeFraction``, with

  - ``hourlyTVV`` of regClass r: MOVES' HourlyTVV of the regClass, regClassFraction(r) × V,
    where V is the model year's vented mass per vehicle (fleetsim's, which MOVES' convention
    weights by gasoline's share: V = tvv / share); for a model year of several regClasses, each
    regClass's own, as the analysis computes MOVES' TVV-5 regClass by regClass;
  - ``sourceBinActivityFraction``: Σ stmyFraction of the model year's gasoline vehicles of the
    regClass (MOVES' SourceBinDistribution for the process sums to it, to 4.8e-7 in a real run);
  - ``sourceHours``: MOVES' off-network SHP, population × noOfRealDays − SHO, with noOfRealDays
    5 for weekdays (dayID 5) and 2 for weekend days (dayID 2) and SHO the population's driving
    hours in the hour by MOVES' sample (``1 − oMinutes / eMinutes`` of the hour parked:
    :func:`fleetsim.moves.soak_weights.cold_soak_activity`). MOVES computes SHO from VMT and
    speeds, which fleetsim does not model: this is fleetsim's estimate of it;
  - ``opModeFraction``: MOVES' opModeFraction of opModeID 151 (cold soak) on the off-network
    link, its TTG-6 soakActivityFraction (equal to a real MOVES run's to 1e-6);
  - a ``[moves]`` database's own ``SourceHours`` and ``OpModeDistribution`` of the county's
    off-network link replace both estimates (:class:`fleetsim.config.MovesActivity`).

* **The vehicles' own grams** (per-vehicle, and the aggregate methods elsewhere, whose hourly TVV
  is a mean per vehicle of the whole group, driving and hot-soaking vehicles included):
  ``emissionQuant = tvv × population × noOfRealDays``, over the fuel types as the inventories
  share them (:func:`fleetsim.analysis.inventory.fuel_fractions`, the day's shares) and over a
  fuel type's regClasses by their stmyFraction; the four MOVES factors are NaN.

Either way a row is the mean of the run's days of its dayID: grams in that hour of one week's
days of that type (MOVES' hourly output before it is scaled to the month's weeks). I/M is in
emissionQuant as MOVES' TVV-9 leaves it (``IM × IMAdjustFract + non-IM × (1 − IMAdjustFract)``:
fleetsim mixes the leak fractions, the same blend); ``emissionQuantIM`` is MOVES' TVV-9 column
before that blend, every vehicle under I/M (hourlyTVVIM: cumTVVCoeffs' leakFractionIM), in MOVES'
method's rows (NaN in the vehicles' own: a simulated vehicle leaks or not). MOVES drops it from
MOVESOutput, and so does ``fleetsim export``.

References
----------
.. [1] EPA MOVES5, database/MultidayTankVaporVentingCalculator.sql, TVV-8 and TVV-9.
.. [2] EPA MOVES5, TotalActivityGenerator.java (SHP, step 190: sourceHours = SHP off network).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from fleetsim.analysis.comparison import METHOD_COLUMNS
from fleetsim.analysis.inventory import MOVES_METHODS, fuel_fractions
from fleetsim.config import Activity, MovesActivity, Scenario
from fleetsim.moves.fleet import VENTING_FUELS, reg_class_fractions, split_model_year_group
from fleetsim.moves.sample_days import MOVES_WEEKDAY, MOVES_WEEKEND, moves_day_id

#: MOVES' pollutantID of total gaseous hydrocarbons and processID of evap fuel vapor venting.
POLLUTANT_THC, PROCESS_VENTING = 1, 12
#: DayOfAnyWeek.noOfRealDays: the days of a week of each dayID.
REAL_DAYS = {MOVES_WEEKDAY: 5, MOVES_WEEKEND: 2}
#: MOVES' factors, NaN in rows of the vehicles' own grams.
FACTORS = ("hourlyTVV", "sourceBinActivityFraction", "sourceHours", "opModeFraction")


def follows_moves_weights(scenario: Scenario) -> bool:
    """Whether the aggregate methods' hourly TVV is MOVES' HourlyTVV (module docstring)."""
    activity = scenario.activity
    return (scenario.aggregate.convention == "moves" and activity is not None
            and activity.source == "moves-sample" and scenario.aggregate.moves_weights == "moves")


def map_rows(rows: dict, fn) -> dict:
    """Return ``fn`` applied to each array of the analysis' ``moves_rows`` of a method.

    The model year's arrays, and each regClass's of a ``{regClassID: array}``.
    """
    return {key: ({reg: fn(v) for reg, v in value.items()} if isinstance(value, dict)
                  else fn(value)) for key, value in rows.items()}


def run_day_ids(scenario: Scenario, n_days: int) -> np.ndarray:
    """Return MOVES' dayID of each run day (a run without ``[activity]`` starts on a Monday)."""
    first = (scenario.activity or Activity()).first_day
    return moves_day_id(first, np.arange(n_days))


def moves_output(fleet_hourly: pd.DataFrame, scenario: Scenario, fuel_splits: dict,
                 activity_of_day, moves_rows: dict | None = None) -> pd.DataFrame | None:
    """Return the run's movesOutput rows, or None without a MOVES model year of known population.

    Parameters
    ----------
    fleet_hourly : pandas.DataFrame
        The run's fleet_hourly (per group, method and hour: ``tvv_g`` per vehicle).
    scenario : Scenario
    fuel_splits : dict
        Group -> :meth:`fleetsim.engine.summary.GroupTotals.fuel_split`.
    activity_of_day : callable
        ``(source type, run day index) ->`` :class:`fleetsim.moves.soak_weights.ColdSoakActivity`
        of the day (only called where :func:`follows_moves_weights`).
    moves_rows : dict, optional
        ``(group, method) ->`` what the analysis computed beside fleet_hourly's rows on MOVES'
        weights: ``reg_class`` (regClassID -> MOVES' own HourlyTVV of each regClass of a model
        year of several; else the model year's is shared by regClassFraction), ``im`` and
        ``im_reg_class`` (the same with every vehicle under I/M: emissionQuantIM).
    """
    groups = [g for g in scenario.groups if g.moves is not None and g.population is not None]
    if not groups:
        return None
    env = scenario.environment
    zone = env.moves_zone_id
    location = ((zone // 10 // 1000, zone // 10, zone) if zone is not None else (0, 0, 0))
    moves_rule = follows_moves_weights(scenario)
    parts = []
    for g in groups:
        mine = fleet_hourly[fleet_hourly.group == g.name]
        n_days = int(mine["day"].max())
        day_ids = run_day_ids(scenario, n_days)
        activity = ([activity_of_day(g.moves.source_type, d) for d in range(n_days)]
                    if moves_rule else None)
        for method in METHOD_COLUMNS:
            rows = mine[mine.method == method].sort_values("hour")
            if rows.empty or rows["tvv_g"].isna().all():
                continue
            place = _Hours(rows["day"].to_numpy(), rows["moves_hour_id"].to_numpy(), n_days)
            tvv = place(rows["tvv_g"].to_numpy())  # [run day, hourID − 1]
            if moves_rule and method in MOVES_METHODS:
                own = map_rows((moves_rows or {}).get((g.name, method), {}), place)
                parts += _moves_rows(g, method, tvv, day_ids, _Activity(
                    activity, scenario.moves_activity, g.moves.source_type, g.moves.age), own)
            else:
                parts += _own_rows(g, method, tvv, day_ids, scenario, fuel_splits.get(g.name))
    out = pd.concat(parts, ignore_index=True)
    month = env.month if env.month is not None else 0
    out.insert(1, "monthID", np.int32(month))
    for i, (name, value) in enumerate(zip(("stateID", "countyID", "zoneID"), location)):
        out.insert(4 + i, name, np.int32(value))
    out.insert(7, "pollutantID", np.int32(POLLUTANT_THC))
    out.insert(8, "processID", np.int32(PROCESS_VENTING))
    return out


class _Hours:
    """A method's park steps laid out by run day and MOVES hourID.

    (n_days, 24), NaN where the run has no park step (a partial last day, a drive event's hour).
    """

    def __init__(self, day: np.ndarray, hour_id: np.ndarray, n_days: int):
        self.at, self.n_days = (day.astype(int) - 1, hour_id.astype(int) - 1), n_days

    def __call__(self, values) -> np.ndarray:
        out = np.full((self.n_days, 24), np.nan)
        out[self.at] = np.asarray(values, dtype=float)
        return out


def _by_day_id(values: np.ndarray, day_ids: np.ndarray) -> dict[int, np.ndarray]:
    """Return each dayID's mean of the run days' values (rows: run days).

    Over the days that have the hour (0 where none has it).
    """
    out = {}
    for d in sorted(set(day_ids.tolist())):
        mine = values[day_ids == d]
        seen = np.isfinite(mine)
        total = np.where(seen, mine, 0.0).sum(axis=0)
        count = seen.sum(axis=0)
        out[int(d)] = np.divide(total, count, out=np.zeros(mine.shape[1]), where=count > 0)
    return out


def _frame(g, method, day_id, fuel, reg, quant, factors=None, quant_im=None) -> pd.DataFrame:
    name, _ = split_model_year_group(g.name)
    frame = pd.DataFrame({
        "yearID": np.int32(g.moves.year), "dayID": np.int32(day_id),
        "hourID": np.arange(1, 25, dtype=np.int32),
        "sourceTypeID": np.int32(g.moves.source_type), "regClassID": np.int32(reg),
        "fuelTypeID": np.int32(fuel), "modelYearID": np.int32(g.moves.model_year),
        "emissionQuant": quant, "emissionQuantIM": quant_im if quant_im is not None else np.nan,
        "method": method, "group": name})
    for column in FACTORS:
        frame[column] = factors[column] if factors is not None else np.nan
    return frame


class _Activity:
    """A model year's sourceHours and opModeFraction(151) by dayID.

    A MOVES database's own (``[moves]`` SourceHours, OpModeDistribution; an hour it lacks is
    0), else fleetsim's estimate from MOVES' sample (module docstring).
    """

    def __init__(self, of_days, given, source_type: int, age: int):
        self.of_days = of_days
        given = given or MovesActivity()
        # hourDayID -> the database's value, of the model year's age and the source type
        self.hours = {hd: v for st, a, hd, v in given.source_hours
                      if (st, a) == (source_type, age)} if given.source_hours else None
        self.cold = ({hd: v for st, hd, v in given.cold_soak if st == source_type}
                     if given.cold_soak else None)

    def source_hours(self, day_id: int, population: float, day_ids) -> np.ndarray:
        if self.hours is not None:
            return _by_hour_id(self.hours, day_id)
        parked = _by_day_id(np.stack([a.parked for a in self.of_days]), day_ids)[day_id]
        return population * REAL_DAYS[day_id] * parked

    def op_mode_fraction(self, day_id: int, day_ids) -> np.ndarray:
        if self.cold is not None:
            return _by_hour_id(self.cold, day_id)
        return _by_day_id(np.stack([a.cold_soak for a in self.of_days]), day_ids)[day_id]


def _by_hour_id(values: dict, day_id: int) -> np.ndarray:
    """Return a database's hourDayID -> value as hourIDs 1..24 of one dayID (0 if absent)."""
    return np.array([values.get(h * 10 + day_id, 0.0) for h in range(1, 25)])


def _moves_rows(g, method, tvv, day_ids, activity: _Activity, own: dict) -> list[pd.DataFrame]:
    """Return TVV-8/9 on MOVES' HourlyTVV (module docstring).

    ``own``: :func:`moves_output`'s ``moves_rows`` of the group and method (each regClass's own
    HourlyTVV, and the I/M path's), where the analysis computed them.
    """
    fractions = [(dict(row)["regClassID"], f) for f, row in g.moves.gasoline_rows]
    share = sum(f for _, f in fractions)

    def by_reg_class(total, regs):
        """Return regClassID -> dayID -> hourly TVV (its own, else its fraction's share)."""
        if regs:
            return {int(r): _by_day_id(v, day_ids) for r, v in regs.items()}
        days = _by_day_id(total, day_ids)
        return {int(r): {d: f * v / share for d, v in days.items()} for r, f in fractions}

    hourly = by_reg_class(tvv, own.get("reg_class"))
    hourly_im = (by_reg_class(own["im"], own.get("im_reg_class")) if "im" in own else None)
    out = []
    for day_id in sorted(set(day_ids.tolist())):
        hours = activity.source_hours(day_id, g.population, day_ids)
        cold = activity.op_mode_fraction(day_id, day_ids)
        for reg, f in fractions:
            factors = {"hourlyTVV": hourly[int(reg)][day_id],
                       "sourceBinActivityFraction": np.full(24, f),
                       "sourceHours": hours, "opModeFraction": cold}
            weight = (factors["sourceBinActivityFraction"] * factors["sourceHours"]
                      * factors["opModeFraction"])
            out.append(_frame(g, method, day_id, 1, int(reg), weight * factors["hourlyTVV"],
                              factors, (weight * hourly_im[int(reg)][day_id]
                                        if hourly_im is not None else None)))
    return out


def _own_rows(g, method, tvv, day_ids, scenario, split) -> list[pd.DataFrame]:
    """Return the vehicles' own grams over fuel types and regClasses (module docstring)."""
    out = []
    for fuel, fraction in fuel_fractions(method, scenario.aggregate.convention, split).items():
        regs = reg_class_fractions(g.moves.source_type, g.moves.model_year, fuel)
        total = sum(regs.values())
        if fuel not in VENTING_FUELS or total <= 0:
            continue  # MOVES' FuelType.subjectToEvapCalculations: gasoline and E85
        daily = np.broadcast_to(np.asarray(fraction, dtype=float), (tvv.shape[0],))
        grams = _by_day_id(tvv * daily[:, None] * g.population, day_ids)
        for day_id, per_week in grams.items():
            for reg, f in regs.items():
                out.append(_frame(g, method, day_id, fuel, reg,
                                  per_week * REAL_DAYS[day_id] * f / total))
    return out
