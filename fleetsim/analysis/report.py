"""A run's analysis: curves, fits, the aggregate methods, the comparison, the MOVES export rows.

Works from the per-group totals the runner gathered and the group's curve columns (kept in
memory, or read from the vehicles file), batched the same way for any chunking, so the results
are the same bytes however the run was cut.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from fleetsim.aggregate import (
    AverageVehicle,
    SoakPaths,
    aggregate_states,
    daily_vented,
    mixed,
    soak_paths,
    vented,
)
from fleetsim.aggregate.conventions import Weighting, convention_vehicle, weighting
from fleetsim.aggregate.moves import (
    day_ambient_f,
    moves_clock,
    moves_days,
    moves_states,
    moves_weighted,
    step_tank_f,
)
from fleetsim.analysis import fit_kernels
from fleetsim.analysis.bootstrap import Bands, BootstrapGroup, band, bootstrap_group, read_group
from fleetsim.analysis.comparison import BAND_METHODS, METHOD_COLUMNS, compare
from fleetsim.analysis.curves import (
    CURVE_COLUMNS,
    CurveColumns,
    curve_grid,
    group_batches,
    group_curves,
    simulated_curve,
)
from fleetsim.analysis.fit import (
    FitResult,
    PathTarget,
    Physical,
    fit_hyperbola,
    fixed_c,
    physical_check,
    score,
)
from fleetsim.analysis.inventory import Inventories, inventories
from fleetsim.analysis.moves_coeffs import moves_rows
from fleetsim.analysis.moves_output import map_rows, moves_output, run_day_ids
from fleetsim.concurrency import Inline, Workers, fit_workers
from fleetsim.config import WHOLE_FLEET, Scenario
from fleetsim.engine.timeline import Timeline, soak_timeline
from fleetsim.moves.fleet import CURVES
from fleetsim.moves.soak_weights import cold_soak_activity, soak_weights
from fleetsim.physics.curves import TabulatedCurve
from fleetsim.physics.published import PUBLISHED_CURVES

FIT_POINTS = ("weighted", "normalized")
#: The aggregate's X path under each convention (fleetsim's hour by hour, or MOVES5's own).
PATHS = {"fleetsim": aggregate_states, "moves": moves_states}


def _fit_row(group, points, kind, name, curve, s, status, physical: Physical) -> dict:
    coeffs = dict(zip("ABCDEF", getattr(curve, "coefficients", (np.nan,) * 6)))
    return {"group": group, "points": points, "kind": kind, "curve_name": name, **coeffs,
            "slope": float(curve.slope), "rmse_g": s.rmse_g, "rmse_below_200g": s.rmse_below_200g,
            "max_abs_err_g": s.max_abs_err_g, "max_daily_err_g": s.max_daily_err_g,
            "max_daily_rel_err": s.max_daily_rel_err, "n_points": s.n_points, "status": status,
            "tvv_at_0_g": physical.tvv_at_0_g, "min_slope": physical.min_slope,
            "max_slope": physical.max_slope, "physical_to_g": physical.x_max_g,
            "physical": physical.ok}


def _hourly_rows(method, group, timeline: Timeline, values: dict, parked_share,
                 tank_f: np.ndarray | None = None) -> dict:
    """fleet_hourly rows of one method.

    ``tank_f`` is the tank temperature the method used (default: the per-vehicle clock's).
    """
    n = timeline.n_steps
    return {"method": [method] * n, "group": [group] * n,
            "hour": timeline.step_hour.astype(np.int32),
            "day": (timeline.step_day + 1).astype(np.int32),
            "moves_hour_id": timeline.moves_hour_id,
            "ambient_f": timeline.ambient_f[timeline.step_hour],
            "tank_f": timeline.t_now_f if tank_f is None else tank_f, **values,
            "parked_share": parked_share,
            "rel_humidity_pct": (timeline.humidity_pct[timeline.step_hour]
                                 if timeline.humidity_pct is not None else np.full(n, np.nan))}


def rows_frame(rows: list[dict]) -> pd.DataFrame:
    """``pd.concat([pd.DataFrame(r) for r in rows], ignore_index=True)`` built column by column.

    The same frame (columns in order of first appearance, NaN where a part has no such column,
    dtypes promoted as concat does), without a frame per part, which cost a MOVES fleet's hundreds
    of method rows most of their time (benchmarks/README.md). Every value of a part is a sequence of
    the part's length.
    """
    lengths = [len(next(iter(r.values()))) for r in rows]
    keys = dict.fromkeys(k for r in rows for k in r)
    return pd.DataFrame({k: np.concatenate([np.asarray(r[k]) if k in r else np.full(n, np.nan)
                                            for r, n in zip(rows, lengths)])
                         for k in keys})


def combined_groups(scenario: Scenario) -> dict[str, dict[str, float]]:
    """Return the rows that combine groups, with each member's share.

    Every MOVES fleet (its model years) and, for a scenario of several groups, the whole fleet
    (:data:`WHOLE_FLEET`). A share is the member's weight over the members' total, so a combined row
    is the weighted mean per vehicle of the vehicles it covers.
    """
    out: dict[str, dict[str, float]] = {}
    for g in scenario.groups:
        if g.parent is not None:
            out.setdefault(g.parent, {})[g.name] = g.weight
    if len(scenario.groups) > 1:
        out[WHOLE_FLEET] = {g.name: g.weight for g in scenario.groups}
    return {name: {m: w / sum(members.values()) for m, w in members.items()}
            for name, members in out.items()}


def combined_bands(combined: dict, bands: dict[str, Bands]) -> dict[str, Bands]:
    """Bands of the combined rows from the same resamples of every member (stratified)."""
    out = {}
    for name, share in combined.items():
        if not all(m in bands for m in share):
            continue
        methods = set.intersection(*(set(bands[m].replicates) for m in share))
        reps = {method: sum(w * bands[m].replicates[method] for m, w in share.items())
                for method in methods}
        out[name] = Bands(curves={}, daily={k: band(v) for k, v in reps.items()},
                          replicates=reps)
    return out


def roll_up(comparison: pd.DataFrame, combined: dict, bands: dict) -> pd.DataFrame:
    """Add one row per day for each combined group (:func:`combined_groups`).

    Its members' rows weighted by their shares; its bands from the combined resamples where there
    are.
    """
    rows = []
    for name, share in combined.items():
        mine = comparison[comparison.group.isin(share)]
        numeric = [c for c in mine.columns if c not in ("group", "day") and
                   pd.api.types.is_float_dtype(mine[c])]
        weighted = mine[numeric].mul(mine.group.map(share), axis=0)
        out = weighted.groupby(mine.day).sum(min_count=1).reset_index()
        pv = out["per_vehicle_tvv_g"]
        out["rel_diff"] = np.where(pv > 0, out["diff_g"] / pv, np.nan)
        out["fit_rel_diff"] = np.where(pv > 0, out["fit_diff_g"] / pv, np.nan)
        for method in BAND_METHODS:  # percentiles do not add up: combined resamples do
            stem = METHOD_COLUMNS[method]
            have = name in bands and method in bands[name].daily
            for i, q in enumerate(("p05", "p95")):
                out[f"{stem}_tvv_{q}_g"] = (bands[name].daily[method][i][out.day - 1]
                                            if have else np.nan)
        out.insert(0, "group", name)
        rows.append(out[comparison.columns])
    return pd.concat([comparison, *rows], ignore_index=True) if rows else comparison


def whole_fleet_hourly(fleet_hourly: pd.DataFrame, share: dict[str, float]) -> pd.DataFrame:
    """fleet_hourly rows of the whole fleet.

    Every method's hourly means per vehicle, weighted by the groups' shares (the clock's columns are
    the same in every group).
    """
    mine = fleet_hourly[fleet_hourly.group.isin(share)]
    sums = ["tvg_g", "tvv_g", "backpurge_g", "load_g", "parked_share"]
    weighted = mine[sums].mul(mine.group.map(share), axis=0)
    keys = [mine["method"], mine["hour"]]
    out = weighted.groupby(keys, sort=False).sum().reset_index()
    first = mine.drop_duplicates(["method", "hour"]).set_index(["method", "hour"])
    for col in ("day", "moves_hour_id", "ambient_f", "tank_f", "rel_humidity_pct"):
        out[col] = first.loc[list(zip(out["method"], out["hour"])), col].to_numpy()
    out.insert(1, "group", WHOLE_FLEET)
    return out[fleet_hourly.columns]


def conventions(scenario: Scenario) -> tuple[str, ...]:
    """Return the aggregate's conventions a run computes.

    The scenario's first; with ``moves``, also fleetsim's own, so the gap to every vehicle splits
    into averaging and MOVES' conventions.
    """
    main = scenario.aggregate.convention
    return (main,) if main == "fleetsim" else (main, "fleetsim")


def method_name(method: str, convention: str, scenario: Scenario) -> str:
    """``aggregate``, or ``aggregate-fleetsim`` for the second convention of a MOVES run."""
    return method if convention == scenario.aggregate.convention else f"{method}-{convention}"


def traces_table(scenario: Scenario, timeline: Timeline, totals) -> pd.DataFrame | None:
    """Each group's traced vehicles hour by hour (None if none is traced).

    It needs only the run's totals, so it is written before the analysis, and its figure drawn while
    the rest runs.
    """
    parts = []
    for g, tot in zip(scenario.groups, totals):
        n_tr = len(tot.trace("weight"))
        if not n_tr:
            continue
        parts.append(pd.DataFrame({
            "vehicle_id": np.repeat(tot.trace("vehicle_id"), timeline.n_steps),
            "group": g.name,
            "hour": np.tile(timeline.step_hour, n_tr).astype(np.int32),
            "day": np.tile(timeline.step_day + 1, n_tr).astype(np.int32),
            "moves_hour_id": np.tile(timeline.moves_hour_id, n_tr),
            **{f: tot.trace(f).ravel() for f in ("tvg_g", "tvv_g", "load_g")},
            **{f: np.repeat(tot.trace(f), timeline.n_steps)
               for f in ("capacity_fraction", "effective_capacity_g")}}))
    return pd.concat(parts, ignore_index=True) if parts else None


@dataclass
class GroupTables:
    """The tables of the groups' own rows, each group's as its analysis made them.

    Written (:func:`fleetsim.io.report.write_group_tables`), and their figures drawn, while the
    fleet's rows are combined.
    """

    curves: pd.DataFrame
    fits: pd.DataFrame | None  # None with [analysis] fits = false
    coeffs: list[dict]  # cumtvvcoeffs.csv, one row per group (tvvEquation: the Hyperbola)
    moves_coeffs: list[dict] | None  # cumtvvcoeffs_moves.csv, for runs with MOVES fleets
    average_vehicles: pd.DataFrame  # average_vehicles.parquet


@dataclass
class Report(GroupTables):
    """What the analysis computed.

    The group tables and the fleet's (the whole fleet's and the combined groups' rows too), for
    :func:`fleetsim.io.report.write_fleet_tables` to write.
    """

    fleet_hourly: pd.DataFrame
    comparison: pd.DataFrame
    summary: pd.DataFrame
    #: totals, inventory and inventory_monthly, for groups that give a population
    inventories: Inventories | None = None
    #: MOVES' movesOutput rows (analysis/moves_output.py), for MOVES model years of a population
    moves_output: pd.DataFrame | None = None


@dataclass
class _Context:
    """What every group's analysis reads: the scenario, the clock, and the run's files."""

    scenario: Scenario
    timeline: Timeline
    files: Callable[[str], list]  # table name -> its finished file(s)
    curve_batches: Callable[[str], object]  # group name -> its curve columns
    soak_timeline: Timeline | None = None  # spin-up and run together (soak_timeline)
    #: MOVES' days of each (source type, average vehicle) walked, computed once (moves_days_of)
    moves_cache: dict = field(default_factory=dict)

    @property
    def pressure(self) -> float:
        return self.scenario.environment.pressure_inhg

    def path(self, convention: str, vehicle: AverageVehicle) -> dict:
        return PATHS[convention](vehicle, self.timeline, pressure_inhg=self.pressure,
                                 initial_x_g=self.scenario.canister.initial_load_g)

    def method_hourly(self, g, vehicle: AverageVehicle, curve, shares, convention: str,
                      weights: Weighting, path: dict | None = None,
                      soaks: SoakPaths | None = None) -> dict:
        """Return the aggregate method's hourly values for one convention and curve.

        The convention's average vehicle on one curve: its X path (one per soak start, weighted
        by the fleet's soak shares, under per-vehicle activity), MOVES' leak blend for a MOVES
        model year, and the flows weighted by the share of the group the vehicle stands for
        (``weights``, :mod:`fleetsim.aggregate.conventions`). The one function both the
        estimate and every bootstrap resample call, so a band holds its estimate.
        ``path``/``soaks`` pass paths already walked (they do not depend on the curve).
        """
        days, extra = None, {}
        if shares is not None and convention == "moves":
            # A bootstrap resample (no soaks walked) has a vehicle of its own: not kept.
            days = (self.moves_days_of(g, vehicle, keep=False) if soaks is None
                    else self.moves_days_of(g, soaks.vehicle))
        if days is not None:
            # MOVES' own weights of its sample days, not the fleet's shares (docs/conventions.md,
            # "MOVES' soak weights"): independent of the run's history and of its fleet.
            values, extra = self._moves_tvv(g, days, curve, weights)
        elif shares is not None:
            soak = soaks if soaks is not None else self.soak_paths(
                {convention: vehicle}, shares)[convention]
            values = mixed(soak, shares, curve, weights.leak)
        else:
            states = path if path is not None else self.path(convention, vehicle)
            values = {"tvg_g": states["tvg_g"], "tvv_g": vented(states, curve, weights.leak),
                      "backpurge_g": states["backpurge_g"], "load_g": states["load_g"]}
        out = _scaled(values, weights.share)
        if extra:  # MOVES' rows of the method, for moves_output (popped from fleet_hourly's)
            out[MOVES_ROWS] = _scaled_rows(extra, weights.share)
        return out

    def _moves_tvv(self, g, days, curve, weights: Weighting) -> tuple[dict, dict]:
        """Return MOVES' HourlyTVV on its weighted days, and what moves_output reads beside it.

        Several regClasses: MOVES vents each on its own equation and leak blend, and the
        model year's TVV is their sum. For a group of known population (moves_output), the same
        with every vehicle under I/M (MOVES' hourlyTVVIM, emissionQuantIM): ``extra`` holds
        ``reg_class`` (regClassID -> TVV), ``im`` and ``im_reg_class``, unscaled.
        """
        values = moves_weighted(days, curve, self.timeline, weights.leak)
        extra = {}
        if weights.reg_class_terms:
            extra["reg_class"] = self._reg_class_tvv(g, days, curve, weights.reg_class_terms)
            values["tvv_g"] = sum(extra["reg_class"].values())
        im = weights.im
        if im is not None and g.population is not None:
            if im.reg_class_terms:
                extra["im_reg_class"] = self._reg_class_tvv(g, days, curve, im.reg_class_terms)
                extra["im"] = sum(extra["im_reg_class"].values())
            else:
                extra["im"] = moves_weighted(days, curve, self.timeline, im.leak)["tvv_g"]
        return values, extra

    def _reg_class_tvv(self, g, days, curve, terms) -> dict:
        """Each regClass's weighted HourlyTVV on its own curve and leak blend (MOVES' TVV-5)."""
        return {reg: w * moves_weighted(days, reg_class_curve(g, curve, equation), self.timeline,
                                        (lf, k) if lf > 0 else None)["tvv_g"]
                for w, lf, k, equation, reg in terms}

    def moves_days_of(self, g, vehicle: AverageVehicle, keep: bool = True):
        """Return MOVES' days (:func:`~fleetsim.aggregate.moves.moves_days`) of the vehicle.

        Where MOVES' convention weights the group MOVES' way (activity from MOVES' sample days
        and ``[aggregate] moves_weights = "moves"``); else None. ``keep``: remember them for the
        group's other methods (the estimate's vehicles; a resample's are asked for once).
        """
        activity = self.scenario.activity
        if vehicle is None or activity is None or activity.source != "moves-sample":
            return None
        if self.scenario.aggregate.moves_weights != "moves":
            return None
        source_type = g.moves.source_type if g.moves is not None else 21
        key = (source_type, vehicle)
        days = self.moves_cache.get(key)
        if days is None:
            days = moves_days(vehicle, self.timeline, self._moves_weights(source_type),
                              pressure_inhg=self.pressure)
            if keep:
                self.moves_cache[key] = days
        return days

    def _moves_weights(self, source_type: int):
        """Run day d -> MOVES' soak weights of its dayID and temperatures."""
        return lambda d: self._of_day(soak_weights, source_type, d)

    def cold_soak_activity(self, source_type: int, d: int):
        """Return MOVES' TTG-6 of run day d's dayID and temperatures (analysis/moves_output.py)."""
        return self._of_day(cold_soak_activity, source_type, d)

    def _of_day(self, table, source_type: int, d: int):
        """One of MOVES' sample tables (by dayID, of a zone-month) for run day d."""
        clock = moves_clock(self.timeline)
        day_id = int(run_day_ids(self.scenario, self.timeline.n_days)[d])
        return table(day_ambient_f(self.timeline, d), clock.profiles[d], source_type)[day_id]

    def method_daily(self, g, vehicle: AverageVehicle, curve, shares,
                     weights: Weighting) -> np.ndarray:
        """:meth:`method_hourly` under the run's own convention, summed by day [g]."""
        values = self.method_hourly(g, vehicle, curve, shares, self.scenario.aggregate.convention,
                                    weights)
        return np.bincount(self.timeline.step_day, weights=values["tvv_g"],
                           minlength=self.timeline.n_days)

    def soak_paths(self, vehicles: dict[str, AverageVehicle], shares) -> dict:
        """Each convention's soak paths of its own average vehicle (``vehicles``).

        With spin-up days the soaks are walked on the clock of spin-up and run together (a soak
        under way at the run's start began in the spin-up, :func:`soak_timeline`) and cut to the
        run.
        """
        if shares is None:
            return {}
        timeline = self.soak_timeline or self.timeline
        offset = timeline.n_steps - self.timeline.n_steps
        out = {}
        for c, vehicle in vehicles.items():
            paths = soak_paths(PATHS[c], vehicle, timeline, shares,
                               pressure_inhg=self.pressure,
                               initial_x_g=self.scenario.canister.initial_load_g)
            out[c] = paths.cut(offset) if offset else paths
        return out


#: The key of method_hourly's values that holds MOVES' rows for moves_output (no fleet_hourly
#: column): each regClass's HourlyTVV, and the same with every vehicle under I/M.
MOVES_ROWS = "moves_rows"


def _scaled_rows(extra: dict, share: float) -> dict:
    """Return :meth:`_Context._moves_tvv`'s extra rows weighted by the group's share."""
    return map_rows(extra, lambda v: share * v)


def _scaled(values: dict, share: float) -> dict:
    """Return the flows of an average vehicle's path weighted by the share of the group.

    The share the vehicle stands for; X (``load_g``) stays the vehicle's own.
    """
    if share != 1.0:
        for key in ("tvg_g", "tvv_g", "backpurge_g"):
            values[key] = values[key] * share
    return values


@dataclass
class _GroupAnalysis:
    """One group's part of the report."""

    hourly: list = field(default_factory=list)
    curves: list = field(default_factory=list)
    fits: list = field(default_factory=list)
    coeffs: dict | None = None
    summary: dict | None = None
    bands: Bands | None = None
    main_fit: FitResult | None = None
    average_vehicles: list = field(default_factory=list)  # average_vehicles.parquet rows
    split: dict = field(default_factory=dict)  # comparison's split columns, per day
    #: method -> MOVES' rows beside fleet_hourly's for moves_output (:meth:`_Context._moves_tvv`)
    moves_rows: dict = field(default_factory=dict)


def average_vehicle(g, tot) -> AverageVehicle:
    """Return the aggregate method's average vehicle of a group (report IV.b).

    Weighted means over the vehicles that burn the scenario's fuel (fleetsim's convention,
    unscaled).
    """
    return AverageVehicle(headspace_gal=tot.mean("headspace_gal"),
                          average_capacity_g=g.average_capacity_g or tot.mean("canister_g"),
                          backpurge_fraction=tot.mean("backpurge_fraction"),
                          rvp_psi=tot.mean("rvp_psi"), ethanol_pct=tot.mean("ethanol_pct"),
                          tank_gal=tot.mean("tank_gal"), fill_fraction=tot.mean("fill_fraction"))


def average_vehicle_row(g, convention: str, v: AverageVehicle, weights: Weighting) -> dict:
    """One row of average_vehicles.parquet: the vehicle a convention walks for a group."""
    return {"group": g.name, "model_year": g.moves.model_year if g.moves is not None else -1,
            "convention": convention, "tank_gal": v.tank_gal, "fill_fraction": v.fill_fraction,
            "headspace_gal": v.headspace_gal, "canister_g": v.average_capacity_g,
            "backpurge_fraction": v.backpurge_fraction, "leak_fraction": weights.leak_fraction,
            "gasoline_share": weights.share}


def fit_name(points: str, slope_one: bool = False) -> str:
    """Return a fit's name: ``fit-POINTS``, ``fit-slope1-POINTS``."""
    return f"fit{'-slope1' if slope_one else ''}-{points}"


#: A group's fits: (name, the curve fitted, slope 1), in the order of fits.parquet's rows.
GROUP_FITS = tuple((fit_name(points, slope_one), points, slope_one)
                   for points in FIT_POINTS for slope_one in (False, True))


def _fit_requests(grid, curves, targets, k_bar, published) -> dict[str, dict]:
    """Return the free and slope-1 fits of both curves.

    Each fit's name and the arguments of its :func:`~fleetsim.analysis.fit.fit_hyperbola` (computed
    where :func:`start_fits` says).
    """
    c = fixed_c(published)
    return {name: dict(tvg_g=grid, tvv_g=curves[points], slope_one=slope_one, capacity_g=k_bar,
                       path=targets[points], c=c, name=name)
            for name, points, slope_one in GROUP_FITS}


def _fit_rows(g, fits: dict[str, FitResult], grid, curves, targets, published, published_name,
              out: _GroupAnalysis) -> None:
    """fits.parquet's rows of a group: its fits, and the published set scored beside them."""
    for name, points, slope_one in GROUP_FITS:
        fit = fits[name]
        out.fits.append(_fit_row(g.name, points, "slope1" if slope_one else "free", name,
                                 fit.hyperbola, fit.score, fit.status, fit.physical))
    if published is not None:
        # The published sets keep their own shape; the row reports what it does.
        reach = fits[fit_name(FIT_POINTS[0])].physical.x_max_g
        for points_name in FIT_POINTS:
            out.fits.append(_fit_row(g.name, points_name, "published", published_name,
                                     published, score(published, grid, curves[points_name],
                                                      targets[points_name]), "published",
                                     physical_check(published, reach)))


def _methods(paths, tabulated, main_fit, published,
             published_paths) -> dict[tuple[str, str], tuple]:
    """Return the aggregate methods a group's fleet_hourly rows hold.

    In their order (each convention: on the weighted curve, on its fit unless ``main_fit`` is None,
    on a published set), as (method, convention) -> (X path, curve).
    """
    out = {}
    for convention, path in paths.items():
        out["aggregate", convention] = (path, tabulated["weighted"])
        if main_fit is not None:
            out["aggregate-fit", convention] = (path, main_fit.hyperbola)
        if published is not None:
            out["aggregate-published", convention] = (published_paths[convention], published)
    return out


def _method_values(ctx: _Context, g, methods: dict, soaks, published_soaks, shares,
                   weights: dict[str, Weighting]) -> dict[tuple[str, str], dict]:
    """Each of ``methods``' (:func:`_methods`) hourly values."""
    computed = {}
    for (method, convention), (states, curve) in methods.items():
        soak = published_soaks if method == "aggregate-published" else soaks
        computed[method, convention] = ctx.method_hourly(
            g, None, curve, shares, convention, weights[convention], path=states,
            soaks=soak.get(convention))
    return computed


def _method_rows(ctx: _Context, g, order: dict, computed: dict, parked_share,
                 out: _GroupAnalysis) -> None:
    """fleet_hourly rows of the aggregate methods, in ``order`` (:func:`_methods`' keys)."""
    # MOVES' convention resets the tank temperature every day: its rows say so.
    tank_f = {"moves": step_tank_f(ctx.timeline)} if any(c == "moves" for _, c in order) else {}
    for method, convention in order:
        name = method_name(method, convention, ctx.scenario)
        values = dict(computed[method, convention])
        moves_rows = values.pop(MOVES_ROWS, None)
        if moves_rows:
            out.moves_rows[name] = moves_rows
        out.hourly.append(_hourly_rows(name, g.name, ctx.timeline, values, parked_share,
                                       tank_f=tank_f.get(convention)))


def _bootstrap(ctx: _Context, gi, g, grid, main_fit, published, published_cap,
               shares) -> Bands:
    scenario, timeline = ctx.scenario, ctx.timeline
    columns, daily_tvv = read_group(ctx.files("vehicles"), ctx.files("vehicle_daily"),
                                    g.name, timeline.n_days)
    convention = scenario.aggregate.convention
    def mine(v):  # a resample's means, as the run's convention walks them
        return convention_vehicle(convention, g.moves, v)

    return bootstrap_group(BootstrapGroup(
        seed=scenario.seed, group_index=gi, n_boot=scenario.analysis.bootstrap,
        columns=columns, daily_tvv=daily_tvv, grid=grid,
        average_capacity_g=g.average_capacity_g,
        paths=lambda v: ctx.path(convention, mine(v)),
        aggregate_daily=lambda v, curve, venting_share: ctx.method_daily(
            g, mine(v), curve, shares, weighting(convention, g.moves, venting_share)),
        timeline=timeline, main_fit=main_fit.hyperbola if main_fit is not None else None,
        fit_points=scenario.analysis.fit_curve,
        published=published, published_capacity_g=published_cap, c=fixed_c(published)))


@dataclass
class PreparedGroup:
    """The first half of a group's analysis (:func:`prepare_group`).

    Its fits' arguments by name (``fit_requests``; none with ``[analysis] fits = false``) and what
    its second half (:func:`finish_group`) reads.
    """

    gi: int
    g: object
    tot: object
    out: _GroupAnalysis
    per_vehicle: dict
    avg: AverageVehicle
    weights: dict
    paths: dict
    shares: np.ndarray
    soaks: dict
    published: _Published
    grid: np.ndarray
    tabulated: dict
    curves: dict
    share: float
    targets: dict
    computed: dict
    fit_requests: dict


@dataclass(frozen=True)
class _Published:
    """The group's published curve (None: none named), its capacity and its paths."""

    name: str | None = None
    curve: object = None
    capacity_g: float | None = None
    paths: dict = field(default_factory=dict)
    soaks: dict = field(default_factory=dict)


def _published(ctx: _Context, g, avg: AverageVehicle, vehicles: dict, shares) -> _Published:
    """Return the group's published curve (its own, else the scenario's) in each convention."""
    scenario = ctx.scenario
    name = g.published_curve or scenario.aggregate.published_curve
    if not name:
        return _Published()
    cap = g.published_capacity_g or scenario.aggregate.published_capacity_g
    on_published = dataclasses.replace(avg, average_capacity_g=cap or avg.average_capacity_g)
    published_vehicles = {c: convention_vehicle(c, g.moves, on_published) for c in vehicles}
    return _Published(name, PUBLISHED_CURVES[name], cap,
                      {c: ctx.path(c, v) for c, v in published_vehicles.items()},
                      ctx.soak_paths(published_vehicles, shares))


def reg_class_curve(g, curve, equation: str):
    """Return the curve a regClass of tvvEquation ``equation`` vents on.

    Where the method's curve is MOVES' published curve of the group's own regClass, that
    regClass's own published curve; any other curve (fleetsim's, a fit, a user's) as it is.
    """
    own = CURVES[g.moves.tvv_equation]
    if g.published_curve == own and curve is PUBLISHED_CURVES[own]:
        return PUBLISHED_CURVES[CURVES[equation]]
    return curve


def prepare_group(ctx: _Context, gi: int, g, tot) -> PreparedGroup:
    """Return a group's first half.

    Its per-vehicle rows, average vehicles and paths, curves, the aggregate methods that need no
    fit, the split of the gap, and its fits' arguments.
    """
    scenario, timeline = ctx.scenario, ctx.timeline
    out = _GroupAnalysis()
    per_vehicle = {f: v / tot.weight_sum for f, v in tot.hourly.items()}
    out.hourly.append(_hourly_rows("per-vehicle", g.name, timeline, per_vehicle,
                                   tot.parked_share))
    # The average vehicle of the aggregate method under each convention
    # (aggregate/conventions.py): its X path does not depend on the curve.
    avg = average_vehicle(g, tot)
    k_bar = avg.average_capacity_g
    vehicles = {c: convention_vehicle(c, g.moves, avg) for c in conventions(scenario)}
    weights = {c: weighting(c, g.moves, tot.venting_share) for c in vehicles}
    out.average_vehicles = [average_vehicle_row(g, c, v, weights[c])
                            for c, v in vehicles.items()]
    paths = {c: ctx.path(c, v) for c, v in vehicles.items()}
    # Per-vehicle activity: one average vehicle per soak, weighted by the fleet's shares.
    shares = tot.soak_shares()
    soaks = ctx.soak_paths(vehicles, shares)
    published = _published(ctx, g, avg, vehicles, shares)
    # Curves of the group (report IV.a and VI) on the grid and on every aggregate X path.
    grid = curve_grid(tot.max_effective_capacity_g, scenario.analysis.curve_max_tvg_g,
                      scenario.analysis.curve_points)
    # MOVES' algorithm walked by fleetsim's unscaled vehicle, for the split of the gap.
    unscaled = {}
    if "moves" in vehicles and vehicles["moves"] is not avg:
        unscaled = {"vehicle": avg, "path": ctx.path("moves", avg),
                    "soaks": ctx.soak_paths({"moves": avg}, shares).get("moves")}
    moves_alone = unscaled or ({"vehicle": avg, "path": paths["moves"],
                                "soaks": soaks.get("moves")} if "moves" in paths else {})
    # MOVES' weighted days reach X of their own (every initial hour of a day).
    walked = [v for v in (vehicles.get("moves"), moves_alone.get("vehicle")) if v is not None]
    moves_x = [{"x_start_g": d.points(), "load_g": d.points()}
               for v in walked for d in (ctx.moves_days_of(g, v) or ())]
    tabulated, curves, share = _group_curve_values(ctx, g, tot, grid, k_bar, [
        *paths.values(), *(c.states for c in soaks.values()), *moves_x,
        *([unscaled["path"]] + ([unscaled["soaks"].states] if unscaled["soaks"] is not None
                                else []) if unscaled else [])])
    # Fits, fitted and scored on the curve's points and on the daily TVV along the path of
    # the run's own aggregate convention (where MOVES will use them).
    main_path = paths[scenario.aggregate.convention]
    targets = {name: PathTarget(main_path, timeline.step_day, timeline.n_days,
                                daily_vented(main_path, tabulated[name], timeline))
               for name in FIT_POINTS}
    # The aggregate methods that need no fit, and the split of the gap, before the fits are
    # asked for (their rows are laid out with the fit's, in order, in finish_group).
    computed = _method_values(ctx, g, _methods(paths, tabulated, None, published.curve,
                                               published.paths),
                              soaks, published.soaks, shares, weights)
    out.split = _split_parts(ctx, g, tot, moves_alone, computed, shares, tabulated["weighted"])
    requests = (_fit_requests(grid, curves, targets, k_bar, published.curve)
                if scenario.analysis.fits else {})
    return PreparedGroup(gi, g, tot, out, per_vehicle, avg, weights, paths, shares, soaks,
                         published, grid, tabulated, curves, share, targets, computed,
                         requests)


def _group_curve_values(ctx: _Context, g, tot, grid, k_bar, every_path):
    """Return the group's curves at every X its paths reach and on the grid.

    At every X its paths reach: tabulated, for the aggregate. Also the simulated points' curve
    with its weight share.
    """
    points = np.concatenate([grid, *(p[k].ravel() for p in every_path
                                     for k in ("x_start_g", "load_g"))])
    # Each distinct X once (the soak paths repeat most of theirs): a repeated point only adds
    # empty bins to the curves' sums (threshold_sums), so the values are the same bytes. (A
    # sort, then the grid looked up in it: unique's inverse of every point was an argsort.)
    points = np.unique(points)
    at_points = group_curves(ctx.curve_batches(g.name), points, k_bar)
    tabulated = {name: TabulatedCurve(points, at_points[name]) for name in FIT_POINTS}
    on_grid = np.searchsorted(points, grid)
    curves = {name: values[on_grid] for name, values in at_points.items()}
    tr_w = tot.trace("weight")
    share = 1.0
    if len(tr_w):
        curves["simulated"], share = simulated_curve(tot.trace("tvg_g"), tot.trace("tvv_g"),
                                                     tr_w, grid)
    return tabulated, curves, share


def finish_group(ctx: _Context, prep: PreparedGroup, fits: dict[str, FitResult]
                 ) -> _GroupAnalysis:
    """Return a group's second half.

    Given its fits (:func:`prepare_group`'s ``fit_requests`` answered): the fits' rows, bootstrap
    bands, the curves' rows, every aggregate method's rows, the export row and the summary.
    """
    scenario, g, out, curves, grid = ctx.scenario, prep.g, prep.out, prep.curves, prep.grid
    published = prep.published
    main, main_fit = scenario.analysis.fit_curve, None
    if scenario.analysis.fits:
        _fit_rows(g, fits, grid, curves, prep.targets, published.curve, published.name, out)
        main_fit = out.main_fit = fits[fit_name(main)]
        curves["fit"] = main_fit.hyperbola(grid)
        curves["fit-slope1"] = fits[fit_name(main, slope_one=True)].hyperbola(grid)
    if published.curve is not None:
        curves["published"] = published.curve(grid)
    if scenario.analysis.bootstrap:
        out.bands = _bootstrap(ctx, prep.gi, g, grid, main_fit, published.curve,
                               published.capacity_g, prep.shares)
    out.curves.append(_curves_frame(g.name, grid, curves, prep.share, out.bands))
    order = _methods(prep.paths, prep.tabulated, main_fit, published.curve, published.paths)
    computed = prep.computed
    computed.update(_method_values(ctx, g, {k: v for k, v in order.items() if k not in computed},
                                   prep.soaks, published.soaks, prep.shares, prep.weights))
    _method_rows(ctx, g, order, computed, prep.tot.parked_share, out)
    tot, avg = prep.tot, prep.avg
    if main_fit is not None:
        out.coeffs = coeffs_row(g.name, main_fit.hyperbola, CoeffsColumns(
            points=main, rmse_g=main_fit.score.rmse_g,
            average_canister_capacity_g=avg.average_capacity_g, tank_gal=tot.mean("tank_gal"),
            fill_fraction=tot.mean("fill_fraction"), headspace_gal=avg.headspace_gal,
            backpurge_fraction=avg.backpurge_fraction))
    tvg = float(prep.per_vehicle["tvg_g"].sum())
    tvv = float(prep.per_vehicle["tvv_g"].sum())
    out.summary = {"group": g.name, "vehicles": tot.n_vehicles, "tvg_g": tvg, "tvv_g": tvv,
                   "vented_share": tvv / tvg if tvg > 0 else np.nan}
    return out


def _curves_frame(group: str, grid, curves: dict, share: float, bands) -> pd.DataFrame:
    """One frame of the group's curves.

    Source after source on the grid (one frame, not one a source: building a frame costs more than
    its rows here).
    """
    sources, n = list(curves), len(grid)
    band_of = [bands.curves.get(s) if bands is not None else None for s in sources]
    no_band = np.full(n, np.nan)
    return pd.DataFrame({
        "group": group, "source": np.repeat(np.array(sources, dtype=object), n),
        "tvg_g": np.tile(grid, len(sources)), "tvv_g": np.concatenate(list(curves.values())),
        "weight_share": np.concatenate([np.broadcast_to(share if s == "simulated" else 1.0, n)
                                        for s in sources]),
        "tvv_p05_g": np.concatenate([b[0] if b is not None else no_band for b in band_of]),
        "tvv_p95_g": np.concatenate([b[1] if b is not None else no_band for b in band_of])})


def _split_parts(ctx: _Context, g, tot, moves_alone: dict, computed: dict, shares,
                 curve) -> dict[str, np.ndarray]:
    """Return the parts of the gap between every vehicle and MOVES, per day [g/veh].

    Each computed on its own.

    What leakers vent beyond k·TVG (``leak_canister_tvv_g``: fleetsim's leakers load the rest into
    their canisters; MOVES' blend does not). Then MOVES' algorithm walked by fleetsim's unscaled
    average vehicle (``moves_alone``: its path and soak paths) on the fleet's soak shares, less the
    aggregate under fleetsim's convention (``moves_algorithm_tvv_g``: TVG window, overnight cap,
    tail); the same on MOVES' own weights less on the fleet's shares (``moves_weights_tvv_g``:
    MOVES' double count, cold-soak minutes and five-day cap; 0 where MOVES' weights do not apply);
    and the aggregate under MOVES' convention less the unscaled vehicle on the same weights
    (``moves_scaling_tvv_g``: MOVES' scaling of a model year's average vehicle by gasoline's
    share; 0 for groups that are not MOVES model years). ``computed``: the aggregate methods'
    hourly values (:func:`_method_values`).
    """
    n_days = ctx.timeline.n_days
    out = {"leak_canister_tvv_g": tot.leak_canister_tvv(n_days)}
    names = ("moves_algorithm_tvv_g", "moves_weights_tvv_g", "moves_scaling_tvv_g")
    aggregate_moves = computed.get(("aggregate", "moves"))
    if aggregate_moves is None:
        return {**out, **{name: np.full(n_days, np.nan) for name in names}}
    weights = weighting("fleetsim", g.moves, tot.venting_share)

    on_moves = ctx.method_hourly(g, moves_alone["vehicle"], curve, shares, "moves", weights,
                                 path=moves_alone["path"], soaks=moves_alone["soaks"])["tvv_g"]
    on_fleet = on_moves  # where MOVES' weights do not apply, the fleet's are the aggregate's
    if shares is not None and ctx.moves_days_of(g, moves_alone["vehicle"]) is not None:
        on_fleet = _scaled(mixed(moves_alone["soaks"], shares, curve, weights.leak),
                           weights.share)["tvv_g"]
    fleetsim = computed[("aggregate", "fleetsim")]["tvv_g"]
    day = ctx.timeline.step_day
    for name, part in zip(names, (on_fleet - fleetsim, on_moves - on_fleet,
                                  aggregate_moves["tvv_g"] - on_moves)):
        out[name] = np.bincount(day, weights=part, minlength=n_days)
    return out


@dataclass(frozen=True)
class CoeffsColumns:
    """A ``cumtvvcoeffs.csv`` row's columns beside its curve.

    The curve the fit was fitted to (``points``), its RMSE [g] and the average vehicle's K̄ [g],
    tank [gal], fill, headspace [gal] and bp.
    """

    points: str
    rmse_g: float
    average_canister_capacity_g: float
    tank_gal: float
    fill_fraction: float
    headspace_gal: float
    backpurge_fraction: float


def coeffs_row(group: str, h, columns: CoeffsColumns) -> dict:
    """One row of ``cumtvvcoeffs.csv`` (its columns: :data:`fleetsim.io.moves_export.COLUMNS`).

    ``tvvEquation`` is the :class:`~fleetsim.physics.hyperbola.Hyperbola`, written as a MOVES
    expression.
    """
    c = columns
    coeffs = dict(zip("ABCDEF", (float(v) for v in h.coefficients)))
    return {"group": group, "tvvEquation": h, **coeffs, "slope": h.slope,
            "averageCanisterCapacity": c.average_canister_capacity_g, "tankSize": c.tank_gal,
            "tankFillFraction": c.fill_fraction, "headspace_gal": c.headspace_gal,
            "backPurgeFactor": c.backpurge_fraction, "fit_points": c.points,
            "rmse_g": c.rmse_g}


#: Runs with at least this many fits send them to a worker process.
POOL_MIN_FITS = 16


def start_fits(scenario: Scenario) -> Inline | Workers:
    """Where the run's fits will be computed (:func:`fleetsim.concurrency.fit_workers`).

    The run starts it before it steps the fleet, its kernels loaded first, so that a forked worker
    has them by the time the first fit is asked for.
    """
    n_fits = len(GROUP_FITS) * len(scenario.groups) if scenario.analysis.fits else 0
    if n_fits >= POOL_MIN_FITS:
        fit_kernels.warm_up()
    return fit_workers(n_fits, POOL_MIN_FITS)


class Analysis:
    """A run's analysis, group by group.

    :meth:`start` a group's first half (its curves, paths and soak paths, the aggregate methods that
    need no fit; its fits sent to the pool) once the group is stepped, which the run does while it
    steps the next groups, and the second half (the rows of its fits and of the aggregate on them)
    of every group whose fits are back (without a bootstrap); then :meth:`finish` every group left
    and the fleet's tables.

    The curves come from the run's kept curve columns (:class:`~.curves.CurveColumns`) where it
    kept them, else from the vehicles file(s): ``files(table)`` gives a table's files once they
    are whole on disk, so a group whose curves must be read is started only by :meth:`finish`.
    The fits are computed by ``pool`` (default: :func:`start_fits`), which :meth:`finish`
    closes; a failure kills it. The numbers do not depend on when a group is started.
    """

    def __init__(self, scenario: Scenario, timeline: Timeline, files: Callable[[str], list],
                 pool: Inline | Workers | None = None):
        self.scenario, self.files = scenario, files
        self.curve_columns: CurveColumns | None = None
        self.ctx = _Context(scenario, timeline, files, self._curve_batches,
                            soak_timeline(scenario))
        self.pool = start_fits(scenario) if pool is None else pool
        self.halves: dict[int, tuple] = {}  # a group's second half and its fits' futures
        self.parts: dict[int, _GroupAnalysis] = {}  # the groups whose second half is done

    def _curve_batches(self, group: str):
        columns = self.curve_columns
        kept = columns.batches(group) if columns is not None else None
        return kept if kept is not None else group_batches(self.files("vehicles"), group,
                                                           CURVE_COLUMNS)

    def start(self, gi: int, tot, curve_columns: CurveColumns | None = None) -> None:
        """Group ``gi``'s first half, its fits submitted as soon as it asks (once a group)."""
        if curve_columns is not None:
            self.curve_columns = curve_columns
        if gi in self.halves:
            return
        try:
            prep = prepare_group(self.ctx, gi, self.scenario.groups[gi], tot)
            self.halves[gi] = (prep, {name: self.pool.submit(fit_hyperbola, **arguments)
                                      for name, arguments in prep.fit_requests.items()})
            if not self.scenario.analysis.bootstrap:
                self._finish_answered()
        except BaseException:
            self.pool.kill()
            raise

    def _results(self, prep: PreparedGroup, futures: dict) -> dict:
        """Return the group's fits: what the worker has not started is fitted here."""
        if isinstance(self.pool, Inline):
            return self.pool.results(futures)
        return self.pool.results(futures, fit_hyperbola,
                                 {name: ((), a) for name, a in prep.fit_requests.items()})

    def _finish_answered(self) -> None:
        """Return the second half of every group started whose fits are all back.

        So that it too is done while the next groups step. Not with a bootstrap: its resamples read
        the run's files, whole only once the fleet is stepped.
        """
        for gi, (prep, futures) in self.halves.items():
            if gi not in self.parts and all(f.done() for f in futures.values()):
                self.parts[gi] = finish_group(self.ctx, prep, self._results(prep, futures))

    def finish(self, totals, curve_columns: CurveColumns | None = None,
               on_group_tables: Callable[[GroupTables], None] | None = None) -> Report:
        """Every group's first half not yet started, then the second halves not done yet, in order.

        Each waiting for its own fits only; then the group tables, handed to ``on_group_tables``
        (the run writes them) before the fleet's tables are made.
        """
        if curve_columns is not None:
            self.curve_columns = curve_columns
        for gi, tot in enumerate(totals):
            self.start(gi, tot)
        try:
            parts = [self.parts[gi] if gi in self.parts else finish_group(
                self.ctx, self.halves[gi][0], self._results(*self.halves[gi]))
                for gi in range(len(totals))]
        except BaseException:
            self.pool.kill()
            raise
        self.pool.close()
        groups = _group_tables(self.scenario, self.ctx, totals, parts)
        if on_group_tables is not None:
            on_group_tables(groups)
        return _report(self.scenario, totals, parts, groups, self.ctx.cold_soak_activity)

    def kill(self) -> None:
        """Return the run is being abandoned: stop the fits."""
        self.pool.kill()


def analyse(scenario: Scenario, timeline: Timeline, totals, files: Callable[[str], list],
            curve_columns: CurveColumns | None = None,
            pool: Inline | Workers | None = None) -> Report:
    """fleet_hourly, curves, fits, comparison, the MOVES export rows and the run's summary.

    Every group analysed here (:class:`Analysis`, which the run drives group by group).
    """
    return Analysis(scenario, timeline, files, pool).finish(totals, curve_columns)


def _group_tables(scenario: Scenario, ctx: _Context, totals, parts: list) -> GroupTables:
    """curves, fits (with the MOVES export's pooled fits).

    Cumtvvcoeffs rows and the average vehicles, from every group's analysis.
    """
    fits = pd.DataFrame([f for p in parts for f in p.fits])
    moves_coeffs = None
    if not scenario.analysis.fits:
        fits = None  # [analysis] fits = false: no fits, no cumtvvcoeffs*.csv
    elif any(g.moves is not None for g in scenario.groups):
        convention = scenario.aggregate.convention
        moves_coeffs, exported = moves_rows(
            scenario, totals, ctx.curve_batches,
            {g.name: p.main_fit for g, p in zip(scenario.groups, parts)},
            lambda vehicle: ctx.path(convention, vehicle), ctx.timeline)
        fits = mark_exported(fits, scenario, exported)
    else:
        fits = mark_exported(fits, scenario, [])
    return GroupTables(
        curves=pd.concat([c for p in parts for c in p.curves], ignore_index=True),
        fits=fits, coeffs=[p.coeffs for p in parts if p.coeffs is not None],
        moves_coeffs=moves_coeffs,
        average_vehicles=pd.DataFrame([r for p in parts for r in p.average_vehicles]))


def _report(scenario: Scenario, totals, parts: list, groups: GroupTables,
            activity_of_day) -> Report:
    """Return the fleet's tables from every group's analysis, beside the group tables.

    ``activity_of_day``: MOVES' TTG-6 of a run day (:meth:`_Context.cold_soak_activity`).
    """
    bands = {g.name: p.bands for g, p in zip(scenario.groups, parts) if p.bands is not None}
    fleet_hourly = rows_frame([h for p in parts for h in p.hourly])
    combined = combined_groups(scenario)
    drove = {g.name: tot.drove_share() for g, tot in zip(scenario.groups, totals)}
    comparison = compare(fleet_hourly, bands)
    comparison["drove_share"] = [drove[g][d - 1] if drove.get(g) is not None else np.nan
                                 for g, d in zip(comparison["group"], comparison["day"])]
    split = {g.name: p.split for g, p in zip(scenario.groups, parts)}
    for col in SPLIT_COLUMNS:
        comparison[col] = [split[g][col][d - 1] if g in split else np.nan
                           for g, d in zip(comparison["group"], comparison["day"])]
    comparison = roll_up(comparison, combined, combined_bands(combined, bands))
    if WHOLE_FLEET in combined:
        fleet_hourly = pd.concat([fleet_hourly, whole_fleet_hourly(fleet_hourly,
                                                                    combined[WHOLE_FLEET])],
                                 ignore_index=True)
    summary = pd.DataFrame([p.summary for p in parts])
    fuel_splits = {g.name: tot.fuel_split() for g, tot in zip(scenario.groups, totals)}
    sums = [f"aggregate{m}{c}_tvv_g" for c in ("", "_fleetsim")
            for m in ("", "_fit", "_published")]
    totals_by_group = comparison.groupby("group", sort=False)[sums].sum(min_count=1)
    return Report(
        **{f.name: getattr(groups, f.name) for f in dataclasses.fields(GroupTables)},
        fleet_hourly=fleet_hourly, comparison=comparison,
        summary=summary.merge(totals_by_group.reset_index(), on="group", how="left"),
        inventories=inventories(comparison, scenario, combined, fuel_splits),
        moves_output=moves_output(fleet_hourly, scenario, fuel_splits, activity_of_day, {
            (g.name, m): v for g, p in zip(scenario.groups, parts)
            for m, v in p.moves_rows.items()}))


#: The comparison's columns that split the gap between every vehicle and MOVES.
SPLIT_COLUMNS = ("leak_canister_tvv_g", "moves_algorithm_tvv_g", "moves_weights_tvv_g",
                 "moves_scaling_tvv_g")

def mark_exported(fits: pd.DataFrame, scenario: Scenario, exported) -> pd.DataFrame:
    """fits.parquet's ``exported`` and ``model_year_group`` columns.

    Which fit is the ``tvvEquation`` of cumtvvcoeffs_moves.csv, and each row's MOVES
    modelYearGroupID (-1 where the group is no MOVES model year). Pooled export fits become rows of
    their own.
    """
    main = scenario.analysis.fit_curve
    myg = {g.name: g.moves.model_year_group for g in scenario.groups if g.moves is not None}
    fits = fits.assign(exported=False, model_year_group=fits["group"].map(myg).fillna(-1)
                       .astype("int64"))
    extra = []
    for group, model_year_group, pooled in exported:
        if pooled is None:
            own = ((fits["group"] == group) & (fits["points"] == main)
                   & (fits["kind"] == "free"))
            fits.loc[own, "exported"] = True
        else:
            extra.append({**_fit_row(group, main, "export", pooled.hyperbola.name,
                                     pooled.hyperbola, pooled.score, pooled.status,
                                     pooled.physical),
                          "exported": True, "model_year_group": model_year_group})
    if extra:
        fits = pd.concat([fits, pd.DataFrame(extra)], ignore_index=True)
    return fits
