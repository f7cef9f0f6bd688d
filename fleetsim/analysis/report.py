"""A run's analysis: curves, fits, the aggregate methods, the comparison, the MOVES export.

Works from the per-group totals the runner gathered and the group's curve columns (kept in
memory, or read from the vehicles file), batched the same way for any chunking, so the results
are the same bytes however the run was cut.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from fleetsim.aggregate import (
    AverageVehicle,
    aggregate_states,
    daily_vented,
    mixed,
    soak_paths,
    vented,
)
from fleetsim.analysis.bootstrap import Bands, bootstrap_group, read_group
from fleetsim.analysis.comparison import compare
from fleetsim.analysis.curves import (
    CURVE_COLUMNS,
    CurveColumns,
    curve_grid,
    group_batches,
    group_curves,
    simulated_curve,
)
from fleetsim.analysis.fit import FitResult, PathTarget, fit_hyperbola, score
from fleetsim.engine.timeline import Timeline
from fleetsim.io import moves_export
from fleetsim.moves.aggregate import moves_states
from fleetsim.params.hyperbola_sets import PUBLISHED_CURVES
from fleetsim.physics.curves import TabulatedCurve
from fleetsim.scenario import Scenario

FIT_POINTS = ("weighted", "normalized")
#: The aggregate's X path under each convention (fleetsim's hour by hour, or MOVES5's own).
PATHS = {"fleetsim": aggregate_states, "moves": moves_states}


def _fit_row(group, points, kind, name, curve, s, status) -> dict:
    coeffs = dict(zip("ABCDEF", getattr(curve, "coefficients", (np.nan,) * 6)))
    return {"group": group, "points": points, "kind": kind, "curve_name": name, **coeffs,
            "slope": float(curve.slope), "rmse_g": s.rmse_g, "rmse_below_200g": s.rmse_below_200g,
            "max_abs_err_g": s.max_abs_err_g, "max_daily_err_g": s.max_daily_err_g,
            "max_daily_rel_err": s.max_daily_rel_err, "n_points": s.n_points, "status": status}


def _hourly_rows(method, group, timeline: Timeline, values: dict, parked_share) -> dict:
    n = timeline.n_steps
    return {"method": [method] * n, "group": [group] * n,
            "hour": timeline.step_hour.astype(np.int32),
            "day": (timeline.step_day + 1).astype(np.int32),
            "ambient_f": timeline.ambient_f[timeline.step_hour],
            "tank_f": timeline.t_now_f, **values, "parked_share": parked_share,
            "rel_humidity_pct": (timeline.humidity_pct[timeline.step_hour]
                                 if timeline.humidity_pct is not None else np.full(n, np.nan))}


def roll_up(comparison: pd.DataFrame, scenario: Scenario) -> pd.DataFrame:
    """Add one row per day for each MOVES fleet: its model years' rows weighted by their shares
    of the fleet (MOVES' age distribution as drawn), named for the fleet."""
    parents = {}
    for g in scenario.groups:
        if g.parent is not None:
            parents.setdefault(g.parent, []).append(g)
    rows = []
    for parent, parts in parents.items():
        total = sum(p.weight for p in parts)
        share = {p.name: p.weight / total for p in parts}
        mine = comparison[comparison.group.isin(share)]
        numeric = [c for c in mine.columns if c not in ("group", "day") and
                   pd.api.types.is_float_dtype(mine[c])]
        weighted = mine[numeric].mul(mine.group.map(share), axis=0)
        out = weighted.groupby(mine.day).sum(min_count=1).reset_index()
        pv = out["per_vehicle_tvv_g"]
        out["rel_diff"] = np.where(pv > 0, out["diff_g"] / pv, np.nan)
        out["fit_rel_diff"] = np.where(pv > 0, out["fit_diff_g"] / pv, np.nan)
        for c in [c for c in out.columns if c.endswith(("_p05_g", "_p95_g"))]:
            out[c] = np.nan  # percentiles do not add up across model years
        out.insert(0, "group", parent)
        rows.append(out[comparison.columns])
    return pd.concat([comparison, *rows], ignore_index=True) if rows else comparison


def conventions(scenario: Scenario) -> tuple[str, ...]:
    """The aggregate's conventions a run computes: the scenario's first; with ``moves``, also
    fleetsim's own, so the gap to every vehicle splits into averaging and MOVES' conventions."""
    main = scenario.aggregate.convention
    return (main,) if main == "fleetsim" else (main, "fleetsim")


def method_name(method: str, convention: str, scenario: Scenario) -> str:
    """``aggregate``, or ``aggregate-fleetsim`` for the second convention of a MOVES run."""
    return method if convention == scenario.aggregate.convention else f"{method}-{convention}"


def write_traces(scenario: Scenario, timeline: Timeline, totals, writer) -> None:
    """Write traces: each group's traced vehicles hour by hour. It needs only the run's totals,
    so it is written before the analysis, and the figures drawn from it while the rest runs."""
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
            **{f: tot.trace(f).ravel() for f in ("tvg_g", "tvv_g", "load_g")},
            **{f: np.repeat(tot.trace(f), timeline.n_steps)
               for f in ("capacity_fraction", "effective_capacity_g")}}))
    if parts:
        writer.write("traces", pd.concat(parts, ignore_index=True))
    else:
        writer.write_empty("traces")


def analyse(scenario: Scenario, timeline: Timeline, totals, writer,
            curve_columns: CurveColumns | None = None):
    """Write fleet_hourly, curves, fits, comparison and cumtvvcoeffs; return a summary.

    The curves come from ``curve_columns`` where the run kept them, else from the vehicles
    file(s), read once the writer has them whole on disk (so the vehicle tables may still be
    being written when this starts).
    """
    hourly_parts, curve_parts, fit_rows, export_rows, summary = [], [], [], [], []
    bands: dict[str, Bands] = {}
    pressure = scenario.environment.pressure_inhg
    initial = scenario.canister.initial_load_g

    def curve_batches(group: str):
        kept = curve_columns.batches(group) if curve_columns is not None else None
        return kept if kept is not None else group_batches(writer.finished_files("vehicles"),
                                                           group, CURVE_COLUMNS)

    main = scenario.analysis.fit_curve
    for gi, (g, tot) in enumerate(zip(scenario.groups, totals)):
        weight_sum = tot.weight_sum
        per_vehicle = {f: v / weight_sum for f, v in tot.hourly.items()}
        parked_share = tot.parked_share
        hourly_parts.append(_hourly_rows("per-vehicle", g.name, timeline, per_vehicle,
                                         parked_share))

        # The average vehicle of the aggregate method: its X path does not depend on the curve.
        k_bar = g.average_capacity_g or tot.mean("canister_g")
        avg = AverageVehicle(headspace_gal=tot.mean("headspace_gal"), average_capacity_g=k_bar,
                             backpurge_fraction=tot.mean("backpurge_fraction"),
                             rvp_psi=tot.mean("rvp_psi"), ethanol_pct=tot.mean("ethanol_pct"))
        paths = {c: PATHS[c](avg, timeline, pressure_inhg=pressure, initial_x_g=initial)
                 for c in conventions(scenario)}
        # Per-vehicle activity: one average vehicle per soak, weighted by the fleet's shares.
        shares = tot.soak_shares()
        soaks = ({c: soak_paths(PATHS[c], avg, timeline, shares, pressure_inhg=pressure,
                                initial_x_g=initial) for c in paths}
                 if shares is not None else {})
        published_name = g.published_curve or scenario.aggregate.published_curve
        published = PUBLISHED_CURVES[published_name] if published_name else None
        published_cap = g.published_capacity_g or scenario.aggregate.published_capacity_g
        published_paths = {}
        if published is not None:
            vehicle = dataclasses.replace(avg, average_capacity_g=published_cap or k_bar)
            published_paths = {c: PATHS[c](vehicle, timeline, pressure_inhg=pressure,
                                            initial_x_g=initial) for c in paths}
            published_soaks = ({c: soak_paths(PATHS[c], vehicle, timeline, shares,
                                              pressure_inhg=pressure, initial_x_g=initial)
                                for c in paths} if shares is not None else {})

        # Curves of the group (report IV.a and VI) on the grid and on every aggregate X path.
        grid = curve_grid(tot.max_effective_capacity_g, scenario.analysis.curve_max_tvg_g,
                          scenario.analysis.curve_points)
        every_path = [*paths.values(), *(p for c in soaks.values() for p in c.values())]
        points = np.concatenate([grid, *(p[k] for p in every_path
                                         for k in ("x_start_g", "load_g"))])
        at_points = group_curves(curve_batches(g.name), points, k_bar)
        tabulated = {name: TabulatedCurve(points, at_points[name]) for name in FIT_POINTS}
        curves = {name: values[: len(grid)] for name, values in at_points.items()}
        tr_w = tot.trace("weight")
        if len(tr_w):
            curves["simulated"], share = simulated_curve(tot.trace("tvg_g"), tot.trace("tvv_g"),
                                                         tr_w, grid)

        # Fits, fitted and scored on the curve's points and on the daily TVV along the path of
        # the run's own aggregate convention (where MOVES will use them).
        main_path = paths[scenario.aggregate.convention]
        targets = {}
        for name in FIT_POINTS:
            targets[name] = PathTarget(main_path, timeline.step_day, timeline.n_days,
                                       daily_vented(main_path, tabulated[name], timeline))
        fits: dict[str, FitResult] = {}
        for points_name in FIT_POINTS:
            for slope_one in (False, True):
                fit = fit_hyperbola(grid, curves[points_name], slope_one=slope_one,
                                    capacity_g=k_bar, path=targets[points_name],
                                    name=f"fit{'-slope1' if slope_one else ''}-{points_name}")
                fits[fit.hyperbola.name] = fit
                fit_rows.append(_fit_row(g.name, points_name, "slope1" if slope_one else "free",
                                         fit.hyperbola.name, fit.hyperbola, fit.score, fit.status))
        if published is not None:
            for points_name in FIT_POINTS:
                fit_rows.append(_fit_row(g.name, points_name, "published", published_name,
                                         published, score(published, grid, curves[points_name],
                                                          targets[points_name]), "published"))
        main_fit = fits[f"fit-{main}"]
        curves["fit"] = main_fit.hyperbola(grid)
        curves["fit-slope1"] = fits[f"fit-slope1-{main}"].hyperbola(grid)
        if published is not None:
            curves["published"] = published(grid)

        if scenario.analysis.bootstrap:
            columns, daily_tvv = read_group(writer.finished_files("vehicles"),
                                            writer.finished_files("vehicle_daily"),
                                            g.name, timeline.n_days)
            convention = PATHS[scenario.aggregate.convention]
            bands[g.name] = bootstrap_group(
                seed=scenario.seed, group_index=gi, n_boot=scenario.analysis.bootstrap,
                columns=columns, daily_tvv=daily_tvv, grid=grid,
                average_capacity_g=g.average_capacity_g,
                paths=lambda v, convention=convention: convention(
                    v, timeline, pressure_inhg=pressure, initial_x_g=initial),
                timeline=timeline, main_fit=main_fit.hyperbola, fit_points=main,
                published=published, published_capacity_g=published_cap)
            del columns, daily_tvv
        for source, tvv in curves.items():
            band = bands[g.name].curves.get(source) if g.name in bands else None
            curve_parts.append(pd.DataFrame({
                "group": g.name, "source": source, "tvg_g": grid, "tvv_g": tvv,
                "weight_share": share if source == "simulated" else 1.0,
                "tvv_p05_g": band[0] if band is not None else np.nan,
                "tvv_p95_g": band[1] if band is not None else np.nan}))

        # The aggregate method on the weighted curve, on its fit, and on a published set, under
        # each convention the run computes.
        for convention, path in paths.items():
            methods = {"aggregate": (path, tabulated["weighted"]),
                       "aggregate-fit": (path, main_fit.hyperbola)}
            if published is not None:
                methods["aggregate-published"] = (published_paths[convention], published)
            for method, (states, curve) in methods.items():
                if shares is not None:
                    soak = (published_soaks if method == "aggregate-published" else soaks)
                    values = mixed(soak[convention], shares, curve)
                else:
                    values = {"tvg_g": states["tvg_g"], "tvv_g": vented(states, curve),
                              "backpurge_g": states["backpurge_g"], "load_g": states["load_g"]}
                if g.moves is not None:
                    # MOVES' average vehicle of a model year leaks as MOVES blends it:
                    # (1 − lf)·V(X) + lf·k·TVG.
                    lf, k = g.moves.leak_fraction, g.moves.leak_share
                    values["tvv_g"] = (1.0 - lf) * values["tvv_g"] + lf * k * values["tvg_g"]
                hourly_parts.append(_hourly_rows(method_name(method, convention, scenario),
                                                 g.name, timeline, values, parked_share))

        export_rows.append(moves_export.row(
            g.name, main_fit.hyperbola, points=main, rmse_g=main_fit.score.rmse_g,
            average_canister_capacity_g=k_bar, tank_gal=tot.mean("tank_gal"),
            fill_fraction=tot.mean("fill_fraction"), headspace_gal=avg.headspace_gal,
            backpurge_fraction=avg.backpurge_fraction))
        tvg = float(per_vehicle["tvg_g"].sum())
        tvv = float(per_vehicle["tvv_g"].sum())
        summary.append({"group": g.name, "vehicles": tot.n_vehicles, "tvg_g": tvg, "tvv_g": tvv,
                        "vented_share": tvv / tvg if tvg > 0 else np.nan})

    fleet_hourly = pd.concat([pd.DataFrame(p) for p in hourly_parts], ignore_index=True)
    writer.write("fleet_hourly", fleet_hourly)
    writer.write("curves", pd.concat(curve_parts, ignore_index=True))
    writer.write("fits", pd.DataFrame(fit_rows))
    comparison = roll_up(compare(fleet_hourly, bands), scenario)
    drove = {g.name: tot.drove_share() for g, tot in zip(scenario.groups, totals)}
    comparison["drove_share"] = [drove[g][d - 1] if drove.get(g) is not None else np.nan
                                 for g, d in zip(comparison["group"], comparison["day"])]
    writer.write("comparison", comparison)
    moves_export.write_csv(writer.path(moves_export.FILE_NAME), export_rows)
    if any(g.moves is not None for g in scenario.groups):
        moves_export.write_moves_csv(writer.path(moves_export.MOVES_FILE_NAME),
                                     moves_export.moves_rows(scenario, totals, curve_batches))
    summary = pd.DataFrame(summary)
    sums = ["aggregate_tvv_g", "aggregate_fit_tvv_g", "aggregate_fleetsim_tvv_g"]
    totals_by_group = comparison.groupby("group", sort=False)[sums].sum(min_count=1)
    return summary.merge(totals_by_group.reset_index(), on="group", how="left")
