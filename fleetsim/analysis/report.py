"""A run's analysis: curves, fits, the aggregate methods, the comparison, the MOVES export.

Works only from the per-group totals the runner gathered, so it costs the same for any chunking.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from fleetsim.aggregate import AverageVehicle, aggregate_states, vented
from fleetsim.analysis.comparison import compare
from fleetsim.analysis.curves import curve_grid, group_curves, simulated_curve
from fleetsim.analysis.fit import FitResult, fit_hyperbola, score
from fleetsim.engine.timeline import Timeline
from fleetsim.io import moves_export
from fleetsim.io.writer import table_files
from fleetsim.params.hyperbola_sets import PUBLISHED_CURVES
from fleetsim.physics.curves import TabulatedCurve
from fleetsim.scenario import Scenario

FIT_POINTS = ("weighted", "normalized")


def _fit_row(group, points, kind, name, curve, s, status) -> dict:
    coeffs = dict(zip("ABCDEF", getattr(curve, "coefficients", (np.nan,) * 6)))
    return {"group": group, "points": points, "kind": kind, "curve_name": name, **coeffs,
            "slope": float(curve.slope), "rmse_g": s.rmse_g, "rmse_below_200g": s.rmse_below_200g,
            "max_abs_err_g": s.max_abs_err_g, "n_points": s.n_points, "status": status}


def _hourly_rows(method, group, timeline: Timeline, values: dict) -> dict:
    n = timeline.n_steps
    return {"method": [method] * n, "group": [group] * n,
            "hour": timeline.step_hour.astype(np.int32),
            "day": (timeline.step_day + 1).astype(np.int32),
            "ambient_f": timeline.ambient_f[timeline.step_hour],
            "tank_f": timeline.t_now_f, **values}


def analyse(scenario: Scenario, timeline: Timeline, totals, writer, *, figures: bool = True):
    """Write fleet_hourly, curves, fits, comparison, traces and cumtvvcoeffs; return a summary."""
    hourly_parts, curve_parts, fit_rows, trace_parts, export_rows, summary = [], [], [], [], [], []
    pressure = scenario.environment.pressure_inhg
    vehicle_files = table_files(writer.tmp, "vehicles")
    for g, tot in zip(scenario.groups, totals):
        weight_sum = tot.weight_sum
        per_vehicle = {f: v / weight_sum for f, v in tot.hourly.items()}
        hourly_parts.append(_hourly_rows("per-vehicle", g.name, timeline, per_vehicle))

        # The average vehicle of the aggregate method: its X path does not depend on the curve.
        k_bar = g.average_capacity_g or tot.mean("canister_g")
        avg = AverageVehicle(headspace_gal=tot.mean("headspace_gal"), average_capacity_g=k_bar,
                             backpurge_fraction=tot.mean("backpurge_fraction"),
                             rvp_psi=tot.mean("rvp_psi"), ethanol_pct=tot.mean("ethanol_pct"))
        states = aggregate_states(avg, timeline, pressure_inhg=pressure,
                                  initial_x_g=scenario.canister.initial_load_g)

        # Curves of the group (report IV.a and VI) on the grid and on the aggregate's X path.
        grid = curve_grid(tot.max_effective_capacity_g, scenario.analysis.curve_max_tvg_g,
                          scenario.analysis.curve_points)
        points = np.concatenate([grid, states["x_start_g"], states["load_g"]])
        at_points = group_curves(vehicle_files, g.name, points, k_bar)
        curves = {name: values[: len(grid)] for name, values in at_points.items()}
        tr_w = tot.trace("weight")
        if len(tr_w):
            curves["simulated"], share = simulated_curve(tot.trace("tvg_g"), tot.trace("tvv_g"),
                                                         tr_w, grid)
        fits: dict[str, FitResult] = {}
        for points_name in FIT_POINTS:
            for slope_one in (False, True):
                fit = fit_hyperbola(grid, curves[points_name], slope_one=slope_one,
                                    capacity_g=k_bar,
                                    name=f"fit{'-slope1' if slope_one else ''}-{points_name}")
                fits[fit.hyperbola.name] = fit
                fit_rows.append(_fit_row(g.name, points_name, "slope1" if slope_one else "free",
                                         fit.hyperbola.name, fit.hyperbola, fit.score, fit.status))
        published_name = g.published_curve or scenario.aggregate.published_curve
        published = PUBLISHED_CURVES[published_name] if published_name else None
        if published is not None:
            for points_name in FIT_POINTS:
                fit_rows.append(_fit_row(g.name, points_name, "published", published_name,
                                         published, score(published, grid, curves[points_name]),
                                         "published"))
        main = scenario.analysis.fit_curve
        curves["fit"] = fits[f"fit-{main}"].hyperbola(grid)
        curves["fit-slope1"] = fits[f"fit-slope1-{main}"].hyperbola(grid)
        if published is not None:
            curves["published"] = published(grid)
        for source, tvv in curves.items():
            curve_parts.append(pd.DataFrame({
                "group": g.name, "source": source, "tvg_g": grid, "tvv_g": tvv,
                "weight_share": share if source == "simulated" else 1.0}))

        # The aggregate method on the weighted curve, on its fit, and on a published set.
        methods = {"aggregate": (states, TabulatedCurve(points, at_points["weighted"])),
                   "aggregate-fit": (states, fits[f"fit-{main}"].hyperbola)}
        if published is not None:
            cap = g.published_capacity_g or scenario.aggregate.published_capacity_g or k_bar
            published_vehicle = dataclasses.replace(avg, average_capacity_g=cap)
            methods["aggregate-published"] = (aggregate_states(
                published_vehicle, timeline, pressure_inhg=pressure,
                initial_x_g=scenario.canister.initial_load_g), published)
        for method, (path, curve) in methods.items():
            hourly_parts.append(_hourly_rows(method, g.name, timeline, {
                "tvg_g": path["tvg_g"], "tvv_g": vented(path, curve),
                "backpurge_g": path["backpurge_g"], "load_g": path["load_g"]}))

        n_tr = len(tr_w)
        if n_tr:
            ids = tot.trace("vehicle_id")
            trace_parts.append(pd.DataFrame({
                "vehicle_id": np.repeat(ids, timeline.n_steps),
                "group": g.name,
                "hour": np.tile(timeline.step_hour, n_tr).astype(np.int32),
                "day": np.tile(timeline.step_day + 1, n_tr).astype(np.int32),
                **{f: tot.trace(f).ravel() for f in ("tvg_g", "tvv_g", "load_g")},
                **{f: np.repeat(tot.trace(f), timeline.n_steps)
                   for f in ("capacity_fraction", "effective_capacity_g")}}))
        main_fit = fits[f"fit-{main}"]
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
    comparison = compare(fleet_hourly)
    writer.write("comparison", comparison)
    if trace_parts:
        writer.write("traces", pd.concat(trace_parts, ignore_index=True))
    else:
        writer.write_empty("traces")
    moves_export.write_csv(writer.path(moves_export.FILE_NAME), export_rows)
    summary = pd.DataFrame(summary)
    totals_by_group = comparison.groupby("group", sort=False)[
        ["aggregate_tvv_g", "aggregate_fit_tvv_g"]].sum()
    summary = summary.merge(totals_by_group.reset_index(), on="group", how="left")
    if figures:
        from fleetsim import plot

        plot.plot_run(writer.tmp)
    return summary
