"""Every output column: its name, Arrow type, unit and meaning. The one place they are defined.

Each Parquet column carries ``unit`` and ``description`` in its Arrow field metadata; each file's
schema metadata carries ``fleetsim_version`` and ``scenario_sha256``. ``docs/outputs.md`` is
generated from this module's tables (``python -m fleetsim.io.schema``).
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from fleetsim.io.moves_export import COLUMNS
from fleetsim.version import __version__

I64, I32, F64, STR = pa.int64(), pa.int32(), pa.float64(), pa.string()

# (name, type, unit, description)
_VEHICLE_KEYS = [
    ("vehicle_id", I64, "-", "a table group's own vehicle_id, else the vehicle's index in the "
                             "run (groups in scenario order); int64, or string when some table's "
                             "ids are text; (group, vehicle_id) is unique"),
    ("group", STR, "-", "fleet group name"),
]
_DAY = ("day", I32, "day", "day of the run, from 1; day d covers clock hours 24(d-1)+1 .. 24d")
_HOUR = ("hour", I32, "h", "global clock hour at the end of the park step (from 1)")
_HOUR_ID = ("moves_hour_id", I32, "-", "MOVES' hourID of the step, ((hour − 1) mod 24) + 1: the "
                                       "hour from hourID − 1 to hourID o'clock of its day "
                                       "(docs/model.md §8)")

TABLES: dict[str, list[tuple[str, pa.DataType, str, str]]] = {
    "vehicles": _VEHICLE_KEYS + [
        ("weight", F64, "-", "share of the whole fleet (sums to 1 over all vehicles)"),
        ("tank_gal", F64, "gal", "tank size (NaN when only headspace was given)"),
        ("fill_fraction", F64, "-", "fuel fill fraction of the tank"),
        ("headspace_gal", F64, "gal", "tank headspace S = tank × (1 − fill)"),
        ("canister_g", F64, "g", "theoretical canister capacity K (butane working capacity)"),
        ("capacity_fraction", F64, "-", "real-world fraction f of K; K_eff = f·K"),
        ("effective_capacity_g", F64, "g", "f·K, where breakthrough starts"),
        ("initial_load_g", F64, "g", "canister load at the start of day 1: canister."
                                     "initial_load_g, or what the vehicle's [activity] "
                                     "spin_up_days left (mass balance: Σ TVG + initial = "
                                     "Σ TVV + backpurge + drive purge + final load)"),
        ("rvp_psi", F64, "psi", "fuel Reid vapor pressure"),
        ("ethanol_pct", F64, "%", "fuel ethanol content by volume"),
        ("backpurge_fraction", F64, "-", "load share backpurged by a full diurnal cooling leg"),
        ("activity", STR, "-", "where the vehicle's trips come from: fleet-events (the "
                               "scenario's [[events]]), moves-sample (first day …) or "
                               "trips:<file>"),
        ("model_year", I32, "-", "moves_fleet: the vehicle's model year (-1 otherwise)"),
        ("age", I32, "yr", "moves_fleet: its age in the calendar year (-1 otherwise)"),
        ("leaking", pa.bool_(), "-", "moves_fleet: it leaks (a Bernoulli draw with its key's "
                                     "leakFraction, mixed with leakFractionIM by the group's "
                                     "im_coverage)"),
        ("tvv_equation", STR, "-", "moves_fleet: its MOVES TVV equation label, T0…T5 (empty "
                                   "otherwise)"),
        ("fuel_type", STR, "-", "gasoline, diesel, e85 (flex-fuel: burns the scenario's fuel) "
                                "or electric; a moves_fleet vehicle draws it from "
                                "sampleVehiclePopulation, every other vehicle is gasoline. "
                                "Diesel and electric vehicles generate and vent 0 g"),
    ],
    "vehicle_daily": _VEHICLE_KEYS + [
        _DAY,
        ("tvg_g", F64, "g", "tank vapor generated during the day's park hours"),
        ("tvv_g", F64, "g", "tank vapor vented (canister breakthrough)"),
        ("backpurge_g", F64, "g", "vapor returned to the tank by backpurge"),
        ("drive_purge_g", F64, "g", "vapor purged by drives"),
        ("load_end_g", F64, "g", "canister load at the end of the day"),
        ("trips", I32, "-", "[activity] trips started that day (0 with fleet-wide events)"),
        ("drive_min", F64, "min", "minutes of the trips started that day (a trip past midnight "
                                  "counts on its start day)"),
    ],
    "vehicle_hourly": _VEHICLE_KEYS + [
        _HOUR, _DAY, _HOUR_ID,
        ("tvg_g", F64, "g", "tank vapor generated in the hour"),
        ("tvv_g", F64, "g", "tank vapor vented in the hour"),
        ("backpurge_g", F64, "g", "vapor backpurged in the hour"),
        ("load_g", F64, "g", "canister load (per-vehicle) or equivalent TVG X (aggregate) "
                            "after the hour"),
    ],
    "traces": _VEHICLE_KEYS + [
        _HOUR, _DAY, _HOUR_ID,
        ("tvg_g", F64, "g", "tank vapor generated in the hour (traced sample of the group)"),
        ("tvv_g", F64, "g", "tank vapor vented in the hour"),
        ("load_g", F64, "g", "canister load after the hour"),
        ("capacity_fraction", F64, "-", "the vehicle's f (so figures need not read vehicles)"),
        ("effective_capacity_g", F64, "g", "the vehicle's f·K"),
    ],
    "fleet_hourly": [
        ("method", STR, "-", "per-vehicle, aggregate, aggregate-fit or aggregate-published; "
                             "with [aggregate] convention = 'moves' these follow MOVES5 and "
                             "aggregate-fleetsim, aggregate-fit-fleetsim, "
                             "aggregate-published-fleetsim are the same under fleetsim's "
                             "convention"),
        ("group", STR, "-", "fleet group name"),
        _HOUR, _DAY, _HOUR_ID,
        ("ambient_f", F64, "°F", "ambient temperature at the end of the hour"),
        ("tank_f", F64, "°F", "tank temperature at the end of the hour: the clock's, or for "
                              "the aggregate rows under MOVES' convention MOVES' own (each "
                              "day's profile started afresh at hourID 1)"),
        ("tvg_g", F64, "g", "weighted mean per vehicle: tank vapor generated in the hour"),
        ("tvv_g", F64, "g", "weighted mean per vehicle: tank vapor vented in the hour"),
        ("backpurge_g", F64, "g", "weighted mean per vehicle: vapor backpurged in the hour "
                                  "(aggregate: drop of X)"),
        ("load_g", F64, "g", "weighted mean per vehicle: canister load after the hour "
                             "(aggregate: equivalent TVG X)"),
        ("parked_share", F64, "-", "weighted share of the group's vehicles parked in the hour "
                                   "(1 but for [activity] trips)"),
        ("rel_humidity_pct", F64, "%", "MOVES zone's relative humidity at the end of the hour "
                                       "(information only; NaN without moves_zone)"),
    ],
    "curves": [
        ("group", STR, "-", "fleet group name"),
        ("source", STR, "-", "weighted, normalized, simulated, fit, fit-slope1 or published"),
        ("tvg_g", F64, "g", "cumulative (equivalent) tank vapor generated"),
        ("tvv_g", F64, "g", "cumulative tank vapor vented"),
        ("weight_share", F64, "-", "simulated: share of the group's traced weight reaching this "
                                   "TVG; 1 elsewhere"),
        ("tvv_p05_g", F64, "g", "weighted/normalized with [analysis] bootstrap: 5th percentile "
                                "of the resampled curves (NaN elsewhere)"),
        ("tvv_p95_g", F64, "g", "likewise, 95th percentile"),
    ],
    "fits": [
        ("group", STR, "-", "fleet group name"),
        ("points", STR, "-", "curve source the fit was scored on"),
        ("kind", STR, "-", "free, slope1 (asymptotic slope fixed at 1), published, or export (a "
                           "model-year group's pooled fit for cumtvvcoeffs_moves.csv)"),
        ("curve_name", STR, "-", "the published set's name, or fleetsim's fit label"),
        ("A", F64, "1", "hyperbola coefficient A (x² term)"),
        ("B", F64, "1", "hyperbola coefficient B (xy term)"),
        ("C", F64, "1", "hyperbola coefficient C (y² term)"),
        ("D", F64, "1", "hyperbola coefficient D (x term)"),
        ("E", F64, "1", "hyperbola coefficient E (y term)"),
        ("F", F64, "1", "hyperbola coefficient F (constant)"),
        ("slope", F64, "g/g", "asymptotic slope of the hyperbola"),
        ("rmse_g", F64, "g", "root-mean-square error over all points"),
        ("rmse_below_200g", F64, "g", "RMSE over points with TVG < 200 g"),
        ("max_abs_err_g", F64, "g", "largest absolute error"),
        ("max_daily_err_g", F64, "g", "worst |daily TVV − the points' curve's daily TVV| along the "
                                      "aggregate's own X path (where MOVES uses the curve)"),
        ("max_daily_rel_err", F64, "-", "the same relative to that daily TVV, over days of at "
                                        "least 0.05 g (NaN if none)"),
        ("n_points", I64, "-", "points scored"),
        ("status", STR, "-", "ok, or negative-discriminant / not-converged / unphysical with "
                             "detail"),
        ("tvv_at_0_g", F64, "g", "the curve's TVV at X = 0 (physical: within 0.05 g of 0)"),
        ("min_slope", F64, "g/g", "least slope between neighbouring points of a 601-point grid "
                                  "over X = 0 … physical_to_g (physical: >= 0)"),
        ("max_slope", F64, "g/g", "largest such slope (physical: <= 1)"),
        ("physical_to_g", F64, "g", "end of that grid: 3 × the largest TVG of the group's curve "
                                    "and of the aggregate's X path"),
        ("physical", pa.bool_(), "-", "starts at 0, never decreases, never rises faster than X "
                                "(asymptote included) and has a real root over that range; "
                                "every fleetsim fit is"),
        ("exported", pa.bool_(), "-", "this fit is the tvvEquation of cumtvvcoeffs_moves.csv "
                                      "for its model-year group"),
        ("model_year_group", I64, "-", "MOVES' modelYearGroupID of the group (-1: not a MOVES "
                                       "model year)"),
    ],
    "shed_points": [
        ("tvg_g", F64, "g", "cumulative TVG over the record's warming steps (gaps closed)"),
        ("tvv_g", F64, "g", "cumulative breakthrough over the same steps"),
    ],
    "totals": [
        ("group", STR, "-", "fleet group name, a MOVES fleet, or (all) for the whole fleet"),
        ("day", I32, "day", "day of the run, from 1"),
        ("population", F64, "vehicles", "vehicles of the real fleet the row stands for "
                                        "([[groups]] population; a MOVES fleet's split over its "
                                        "model years by their draws; summed for combined rows)"),
        ("per_vehicle_tvv_kg", F64, "kg/day", "every vehicle simulated: the day's TVV per "
                                              "vehicle × population / 1000"),
        ("aggregate_tvv_kg", F64, "kg/day", "the aggregate method, likewise"),
        ("aggregate_fit_tvv_kg", F64, "kg/day", "the aggregate method on the fitted curve"),
        ("aggregate_published_tvv_kg", F64, "kg/day", "the aggregate method on the published "
                                                      "curve (NaN without one)"),
    ],
    "inventory": [
        ("group", STR, "-", "fleet group name, a MOVES fleet, or (all) for the whole fleet "
                            "(a combined row sums its members' rows: do not add it to them)"),
        ("model_year", I32, "-", "the MOVES model year the group is (-1: not a MOVES model year, "
                                 "or a combined row)"),
        ("fuel_type", STR, "-", "gasoline, diesel, e85 or electric (MOVES' fuelTypeID 1, 2, 5, "
                                "9); every vehicle of a group that is no MOVES fleet is gasoline"),
        ("method", STR, "-", "as fleet_hourly's method (per-vehicle: every vehicle simulated; "
                             "aggregate under convention = 'moves': MOVES' method)"),
        ("day", I32, "day", "day of the run, from 1"),
        ("population", F64, "vehicles", "vehicles of the real fleet of this fuel type the row "
                                        "stands for (the group's population × the fuel type's "
                                        "weighted share of its vehicles)"),
        ("tvv_kg", F64, "kg/day", "what they vent in the day: per-vehicle, what the fuel type's "
                                  "own vehicles vented; an aggregate method's average vehicle "
                                  "shared over the fuel types that burn the fuel by their "
                                  "population (under convention = 'moves', MOVES' methods are "
                                  "gasoline's alone); diesel and electric 0"),
    ],
    "inventory_monthly": [
        ("group", STR, "-", "as inventory's group"),
        ("model_year", I32, "-", "as inventory's model_year"),
        ("fuel_type", STR, "-", "as inventory's fuel_type"),
        ("method", STR, "-", "as inventory's method"),
        ("month", I32, "-", "the month the run stands for, 1..12 (its moves_zone or [moves] "
                            "month; -1 when not known)"),
        ("days", F64, "day", "days of that month (February 29 in a leap calendar year of the "
                             "MOVES fleets; 365.25 / 12 when the month is not known)"),
        ("population", F64, "vehicles", "as inventory's population"),
        ("tvv_kg", F64, "kg/month", "the mean of the run's days of inventory's tvv_kg × days"),
    ],
    "moves_output": [
        ("yearID", I32, "-", "MOVES' calendar year of the MOVES fleet"),
        ("monthID", I32, "-", "the month the run stands for (moves_zone or [moves] month; 0 when "
                              "not known)"),
        ("dayID", I32, "-", "MOVES' day type: 5 weekdays, 2 weekend days ([activity] first_day "
                            "names day 1; Monday without [activity])"),
        ("hourID", I32, "-", "MOVES' hourID 1..24: the hour from hourID − 1 to hourID o'clock"),
        ("stateID", I32, "-", "MOVES' stateID of the zone (0 without a MOVES zone)"),
        ("countyID", I32, "-", "MOVES' countyID of the zone, zoneID // 10 (a state zone's is "
                               "FIPS × 1000; 0 without a MOVES zone)"),
        ("zoneID", I32, "-", "MOVES' zoneID (0 without a MOVES zone)"),
        ("pollutantID", I32, "-", "1: total gaseous hydrocarbons"),
        ("processID", I32, "-", "12: evap fuel vapor venting"),
        ("sourceTypeID", I32, "-", "MOVES' source type of the fleet"),
        ("regClassID", I32, "-", "MOVES' regClass (sampleVehiclePopulation's of the fuel type)"),
        ("fuelTypeID", I32, "-", "1 gasoline, 5 E85 (the fuel types MOVES computes venting for)"),
        ("modelYearID", I32, "-", "the model year"),
        ("emissionQuant", F64, "g", "what the population vents in the hour over one week's days "
                                    "of the dayID (MOVES' emissionQuant before it is scaled to "
                                    "the month's weeks): MOVES' TVV-8/9 product of the four "
                                    "factors, or the vehicles' own grams (docs/conventions.md)"),
        ("emissionQuantIM", F64, "g", "MOVES' TVV-9 emissionQuantIM: the same with every "
                                      "vehicle under I/M (leakFractionIM), before TVV-9 blends "
                                      "it into emissionQuant by IMAdjustFract (NaN in rows of "
                                      "the vehicles' own grams)"),
        ("method", STR, "-", "as fleet_hourly's method"),
        ("group", STR, "-", "the MOVES fleet ([[groups]] name) the row is of"),
        ("hourlyTVV", F64, "g/h", "MOVES' HourlyTVV of the regClass, per cold-soaking vehicle "
                                  "and hour (NaN in rows of the vehicles' own grams)"),
        ("sourceBinActivityFraction", F64, "-", "Σ stmyFraction of the model year's vehicles of "
                                                "the fuel type and regClass (NaN likewise)"),
        ("sourceHours", F64, "h", "MOVES' off-network SHP: population × noOfRealDays × the "
                                  "share of the hour parked in MOVES' sample (NaN likewise)"),
        ("opModeFraction", F64, "-", "MOVES' opModeFraction of opModeID 151 (cold soak), its "
                                     "TTG-6 soakActivityFraction (NaN likewise)"),
    ],
    "average_vehicles": [
        ("group", STR, "-", "fleet group name"),
        ("model_year", I32, "-", "the MOVES model year the group is (-1 otherwise)"),
        ("convention", STR, "-", "fleetsim (means over the vehicles that burn the fuel, "
                                 "unscaled) or moves (MOVES' stmyTVVCoeffs: every value of a "
                                 "MOVES model year scaled by gasoline's share)"),
        ("tank_gal", F64, "gal", "tank size (NaN where only headspace is known)"),
        ("fill_fraction", F64, "-", "tank fill fraction"),
        ("headspace_gal", F64, "gal", "headspace the method's TVG is computed with (moves: the "
                                      "scaled tank × (1 − the scaled fill))"),
        ("canister_g", F64, "g", "average canister capacity K̄ the method caps X at"),
        ("backpurge_fraction", F64, "-", "backpurge fraction of a full cooling leg"),
        ("leak_fraction", F64, "-", "share lf of MOVES' leak blend (0 for groups that are not "
                                    "MOVES model years)"),
        ("gasoline_share", F64, "-", "share of the group the vented mass is weighted by: "
                                     "fleetsim, the weighted share of its vehicles that burn "
                                     "the fuel (gasoline and E85); moves, MOVES' share of fuel "
                                     "type 1 (sampleVehiclePopulation)"),
    ],
    "comparison": [
        ("group", STR, "-", "fleet group name"),
        _DAY,
        ("per_vehicle_tvv_g", F64, "g", "weighted mean TVV per vehicle, every vehicle simulated"),
        ("aggregate_tvv_g", F64, "g", "aggregate method on the group's weighted curve"),
        ("aggregate_fit_tvv_g", F64, "g", "aggregate method on the group's fitted hyperbola"),
        ("aggregate_published_tvv_g", F64, "g", "aggregate method on the scenario's published "
                                                "curve (NaN if none named)"),
        ("aggregate_fleetsim_tvv_g", F64, "g", "convention 'moves' only: the aggregate under "
                                               "fleetsim's own convention (NaN otherwise)"),
        ("aggregate_fit_fleetsim_tvv_g", F64, "g", "likewise for aggregate-fit"),
        ("aggregate_published_fleetsim_tvv_g", F64, "g", "likewise for aggregate-published"),
        ("diff_g", F64, "g", "aggregate − per-vehicle"),
        ("rel_diff", F64, "-", "(aggregate − per-vehicle) / per-vehicle (NaN where 0)"),
        ("fit_diff_g", F64, "g", "aggregate-fit − per-vehicle"),
        ("fit_rel_diff", F64, "-", "(aggregate-fit − per-vehicle) / per-vehicle"),
        ("drove_share", F64, "-", "[activity]: weighted share of the group's vehicles with a "
                                  "trip that day (NaN with fleet-wide events)"),
        ("leak_canister_tvv_g", F64, "g", "per-vehicle: what leakers vent beyond k·TVG, weighted "
                                          "mean per vehicle (fleetsim's leaker loads (1 − k)·TVG "
                                          "into its canister; MOVES' blend vents k·TVG and "
                                          "nothing else); 0 without leakers"),
        ("moves_algorithm_tvv_g", F64, "g", "convention = 'moves': MOVES' algorithm (TVG "
                                            "window, overnight cap, tail) walked by fleetsim's "
                                            "unscaled average vehicle on the fleet's own soak "
                                            "shares, less aggregate_fleetsim_tvv_g (NaN under "
                                            "fleetsim's convention)"),
        ("moves_weights_tvv_g", F64, "g", "convention = 'moves': the same walk on MOVES' own soak "
                                          "weights (its double count, cold-soak minutes and "
                                          "five-day cap) less on the fleet's shares (0 where "
                                          "MOVES' weights do not apply; NaN under fleetsim's "
                                          "convention)"),
        ("moves_scaling_tvv_g", F64, "g", "convention = 'moves': the aggregate less MOVES' "
                                          "algorithm walked by fleetsim's unscaled average "
                                          "vehicle on the same weights, the part MOVES' scaling "
                                          "of a model year's average vehicle by gasoline's share "
                                          "makes (0 for groups that are not MOVES model years; "
                                          "NaN under fleetsim's convention)"),
        *[(f"{stem}_tvv_{q}_g", F64, "g",
           f"{'5th' if q == 'p05' else '95th'} percentile of {stem} daily TVV over the "
           "[analysis] bootstrap resamples of vehicles (NaN without bootstrap)")
          for stem in ("per_vehicle", "aggregate", "aggregate_fit", "aggregate_published")
          for q in ("p05", "p95")],
    ],
    # The sweep folder's tables: each point's override values come first, as columns named for
    # their key paths (:func:`sweep_table`), then these.
    "sweep_summary": [
        ("point", I64, "-", "the sweep point, from 0 (runs/point-NNN)"),
        ("group", STR, "-", "fleet group name"),
        ("vehicles", I64, "vehicles", "vehicles simulated in the group"),
        ("tvg_g", F64, "g", "weighted mean TVG per vehicle over the run, every vehicle simulated"),
        ("tvv_g", F64, "g", "weighted mean TVV per vehicle over the run, every vehicle simulated"),
        ("vented_share", F64, "-", "tvv_g / tvg_g"),
        *[(f"{stem}_tvv_g", F64, "g", f"{what}, summed over the run's days")
          for stem, what in (
              ("aggregate", "aggregate method on the group's weighted curve"),
              ("aggregate_fit", "aggregate method on the group's fitted hyperbola"),
              ("aggregate_published", "aggregate method on the published curve (under "
                                      "convention 'moves': MOVES' own method; NaN if none)"),
              ("aggregate_fleetsim", "convention 'moves' only: the aggregate under fleetsim's "
                                     "own convention (NaN otherwise)"),
              ("aggregate_fit_fleetsim", "likewise for aggregate-fit"),
              ("aggregate_published_fleetsim", "likewise for aggregate-published"))],
    ],
}


#: Columns Parquet dictionary-encodes: labels and small integers. Measured values are written
#: plainly: trying a dictionary on millions of distinct floats doubled the write time.
DICTIONARY_COLUMNS = frozenset({"group", "day", "hour", "method", "source", "points", "kind",
                                "curve_name", "status", "activity", "tvv_equation",
                                "model_year", "age", "leaking", "fuel_type", "moves_hour_id",
                                "convention"})


def dictionary_columns(arrow_schema: pa.Schema) -> list[str]:
    return [name for name in arrow_schema.names if name in DICTIONARY_COLUMNS]


def constant_text(value: str, n: int) -> pa.Array:
    """n copies of one string as an Arrow string column, without n Python objects (building
    a 5-million-row group column from an object array took a second): its offsets and bytes
    laid out directly, a third of the time of casting a one-entry dictionary."""
    data = value.encode()
    if len(data) * n >= 2**31:  # past a string column's 32-bit offsets: let Arrow say so
        return pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, dtype=np.int32)),
                                              pa.array([value])).cast(STR)
    offsets = np.arange(n + 1, dtype=np.int32) * np.int32(len(data))
    return pa.StringArray.from_buffers(n, pa.py_buffer(offsets), pa.py_buffer(data * n))


def schema(table: str, scenario_sha256: str = "") -> pa.Schema:
    """The Arrow schema of an output table, with units in field and version in file metadata."""
    fields = [pa.field(name, typ, metadata={"unit": unit, "description": desc})
              for name, typ, unit, desc in TABLES[table]]
    return pa.schema(fields, metadata={"fleetsim_version": __version__,
                                       "scenario_sha256": scenario_sha256, "table": table})


def columns(table: str) -> list[str]:
    return [c[0] for c in TABLES[table]]


def to_arrow(table: str, data, scenario_sha256: str = "") -> pa.Table:
    """Build an Arrow table from a mapping of column -> array (or a DataFrame) in schema order."""
    sch = schema(table, scenario_sha256)
    if "vehicle_id" in sch.names and _is_text(data["vehicle_id"]):
        i = sch.get_field_index("vehicle_id")
        sch = sch.set(i, sch.field(i).with_type(STR))
    arrays = [data[f.name].cast(f.type) if isinstance(data[f.name], pa.Array)
              else pa.array(data[f.name], type=f.type) for f in sch]
    return pa.Table.from_arrays(arrays, schema=sch)


#: The unit a key path's last part names (``fuel.rvp_psi`` -> psi): fleetsim's names carry it.
_KEY_UNITS = {"_psi": "psi", "_f": "°F", "_min": "min", "_g": "g", "_gal": "gal", "_pct": "%",
              "_inhg": "inHg", "_fraction": "-", "_share": "-"}


def key_unit(key: str) -> str:
    """The unit of a scenario key path, from the suffix its name carries ('-' if none)."""
    last = key.rsplit(".", 1)[-1]
    return next((u for suffix, u in _KEY_UNITS.items() if last.endswith(suffix)), "-")


def sweep_table(frame, table: str, overrides: dict[str, str], *, base: str | None = None):
    """A sweep folder's table as Arrow, with units and descriptions like every other table:
    ``overrides`` maps each override column to the key path it holds (first, in that order);
    the rest are the columns of ``table`` (or, with ``base``, of that run table, such as the
    daily parts' ``comparison``) that ``frame`` has, in their order."""
    cols = {c[0]: c for c in TABLES[base or table]}
    if base is None:
        cols.pop("point", None)
    fields = [pa.field(name, pa.float64() if frame[name].dtype.kind == "f" else
                       pa.from_numpy_dtype(frame[name].dtype) if frame[name].dtype.kind in "iub"
                       else STR, metadata={"unit": key_unit(key),
                                           "description": f"the point's value of {key}"})
              for name, key in overrides.items()]
    if base is None:
        fields.insert(0, pa.field("point", I64, metadata={"unit": "-", "description": TABLES[
            table][0][3]}))
    fields += [pa.field(n, t, metadata={"unit": u, "description": d})
               for n, t, u, d in cols.values() if n in frame.columns]
    sch = pa.schema(fields, metadata={"fleetsim_version": __version__, "scenario_sha256": "",
                                      "table": table})
    unknown = set(frame.columns) - set(sch.names)
    if unknown:  # a column the schema does not describe: the schema is the one place for it
        raise ValueError(f"{table}: columns without a schema entry: {sorted(unknown)}")
    return pa.Table.from_arrays([pa.array(frame[f.name].to_numpy(), type=f.type)
                                 if frame[f.name].dtype != object else
                                 pa.array(frame[f.name].tolist(), type=f.type) for f in sch],
                                schema=sch)


def _is_text(values) -> bool:
    """Text vehicle ids (a table's own, like ``E77-7558``) are written as a string column."""
    dtype = getattr(values, "dtype", None)
    if dtype is None:
        return any(isinstance(v, str) for v in values)
    return dtype.kind in "OUS" or str(dtype) in ("string", "str")


_INTRO = """# Output files

Generated from `fleetsim/io/schema.py` and `fleetsim/io/moves_export.py` by
`python -m fleetsim.io.schema > docs/outputs.md` (a test checks it is current). Every Parquet
column carries `unit` and `description` in its Arrow field metadata; each file's schema metadata
carries `fleetsim_version`, `scenario_sha256` and `table`.

A run folder (`outputs/<scenario name>/` or `--out`) holds `manifest.json` (resolved scenario, its
TOML and sha256, fleetsim, Python and dependency versions, seed, engine, chunk size, row counts,
timings (`seconds`, wall seconds from the run's start: `simulation`, stepping the fleet, during
which each group's analysis starts as soon as the group is stepped; `analysis`, the rest of the
analysis and its tables after that; `figures`, the wait for the figures after that; `total`, to the
folder's commit), with `[moves] database` the database (`moves_database`, its password hidden)
and where each MOVES table's values came from (`moves_inputs`, table -> source), the sha256
(`files_sha256`) and size in bytes (`files_bytes`) of every file,
and last `manifest_sha256`, the sha256 of the manifest's own text without that key: `--force`
and `fleetsim plot` replace the folder only while its whole tree is exactly what fleetsim wrote,
every file matching them and the manifest its own seal), the Parquet tables below,
`cumtvvcoeffs.csv` and `figures/NAME.png` (PNG at 110 dpi by default, `--dpi N` for print;
`--figure-format png,pdf,svg` adds vector PDF and SVG files of each figure, for papers).
`vehicle_hourly.parquet` is written only with `--hourly-vehicles`. With `--engine dask`,
`vehicles` and `vehicle_daily` are folders of parts
(`part-gGGG-vNNN.parquet`, read as one dataset by pandas, pyarrow, DuckDB or Spark); everything
else is the same. Rows per vehicle are in vehicle order; row groups hold 2^20 rows, whatever the
chunk size. `fleetsim reconstruct` writes `shed_points.parquet` and a manifest. Runs with MOVES
fleets also write `cumtvvcoeffs_moves.csv` (MOVES' own cumTVVCoeffs schema; `docs/conventions.md`)
and `figures/model_years.png` (the run's last day; `--model-year-day all` on `run` or `plot`
draws a panel a day on one scale, `--model-year-day N` day N; bootstrap bands as error bars).
A figure of groups draws at most 9 panels, each titled with its group, an even spread of the
groups; the daily figure puts the whole fleet's `(all)` first, and its title says how many of
the scenario's groups it draws; every group is in the tables.

A sweep folder (`fleetsim sweep`, `outputs/<sweep name>/` or `--out`) holds `manifest.json`,
`summary.parquet` (table `sweep_summary` below: one row per point and group, `point`, then the
override values as columns named for their key paths with `.`/`[`/`]` as `__`, e.g.
`fuel__rvp_psi`, each with the unit its key names, then the run summary's columns: every method,
MOVES' own `aggregate_published` included), `daily/point=NNN/part-0.parquet` (table
`sweep_daily`: one Parquet dataset, partitioned by point, of each point's `comparison` rows, the
override columns first; read it whole with `pandas.read_parquet("daily")`), `figures/sweep.png`
(unless `--no-figures`: the fleet's TVV per vehicle over the run by method, drawn as what was
swept: a tile map of the states for `environment.moves_zone.state`, a panel a method, or a panel
a month with `environment.moves_zone.month` too; heatmaps for a two-key grid; lines for one
number; unjoined points otherwise; the axes named by the keys with their units), and
`runs/point-NNN/`, each point's complete run folder as above. Their
columns carry units and descriptions, and their files `fleetsim_version` and `table`, like every
other table.

"""


def markdown() -> str:
    """The whole of docs/outputs.md."""
    out = [_INTRO]
    for table, cols in TABLES.items():
        out.append(f"### `{table}`\n\n| column | type | unit | meaning |\n|---|---|---|---|")
        out += [f"| `{n}` | {t} | {u} | {d} |" for n, t, u, d in cols]
        out.append("")
    out.append("### `cumtvvcoeffs.csv`\n\nOne row per group, in MOVES cumTVVCoeffs terms "
               "(the fit of the curve named by `[analysis] fit_curve`).\n\n"
               "| column | unit | meaning |\n|---|---|---|")
    out += [f"| `{n}` | {u} | {d} |" for n, u, d in COLUMNS]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
