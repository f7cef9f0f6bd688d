"""The rows of ``cumtvvcoeffs_moves.csv``.

MOVES' cumTVVCoeffs keys that a run's MOVES fleets cover, each with the run's own fit of its
model-year group and MOVES' own values.

* ``tvvEquation``: the run's own fit. Where one group of the run is the whole model-year group
  (one model year, as 1996 and 1997 are), it is that group's fit of ``[analysis] fit_curve``;
  where several are (the 1978–1995 group), the same kind of fit (fixed C, physical, on the
  curve's points and the daily TVV along the aggregate's path) of their pooled curve, with an
  average vehicle of their pooled means. Either way fits.parquet marks it ``exported``.
* ``leakFraction``, and MOVES' own columns (``backPurgeFactor``, ``averageCanisterCapacity``,
  ``tankSize``, ``tankFillFraction``, the legacy ``tvvTerm*``, ``leakFractionIM``): MOVES'
  values for the key, as its default database holds them. A column the scenario changed (a
  group's own ``canister_g``, say) takes the run's weighted mean instead. The run's own
  leaking share is in vehicles.parquet (``leaking``), not here.
* ``leakEquation``: the key's leak share k (written ``k*TVGdaily``).
"""

from __future__ import annotations

import numpy as np

from fleetsim.aggregate import AverageVehicle, daily_vented
from fleetsim.analysis.curves import curve_grid, group_curves
from fleetsim.analysis.fit import FitResult, PathTarget, fit_hyperbola, fixed_c
from fleetsim.physics.curves import TabulatedCurve
from fleetsim.physics.published import PUBLISHED_CURVES

#: cumTVVCoeffs columns that are MOVES' own and the vehicle attribute whose mean the run has.
MOVES_OWN = {"backPurgeFactor": "backpurge_fraction", "averageCanisterCapacity": "canister_g",
             "tankSize": "tank_gal", "tankFillFraction": "fill_fraction"}
#: The run's mean counts as MOVES' value within this relative difference (rounding only).
SAME_RELATIVE = 1e-9


def export_group_name(reg_class: int, model_year_group: int) -> str:
    """Return the fits.parquet ``group`` of a pooled export fit (a name no user group can take)."""
    return f"(regClass {reg_class}, modelYearGroup {model_year_group})"


def moves_rows(scenario, totals, curve_batches, group_fits: dict[str, FitResult],
               path_of, timeline) -> tuple[list[dict], list[tuple[str, int, FitResult | None]]]:
    """Return the export's rows, and which fit each model-year group exports.

    ``group_fits`` are the groups' own fits of ``[analysis] fit_curve``; ``path_of(vehicle)``
    gives an average vehicle's X path under the run's convention, on ``timeline``. Returns the rows
    (``tvvEquation`` a :class:`~fleetsim.physics.hyperbola.Hyperbola`, ``leakEquation`` the
    leak share: :func:`fleetsim.io.moves_export.write_moves_csv` writes them) and, per
    (regClassID, modelYearGroupID), ``(group, model_year_group, pooled fit or None)``: None
    when the group's own fit is exported.
    """
    by_key: dict[tuple, list] = {}
    for g, tot in zip(scenario.groups, totals):
        if g.moves is not None:
            by_key.setdefault((g.moves.reg_class, g.moves.model_year_group), []).append((g, tot))
    rows, exported = [], []
    for (reg, myg), members in by_key.items():
        if len(members) == 1:
            fit = group_fits[members[0][0].name]
            exported.append((members[0][0].name, myg, None))
        else:
            fit = pooled_fit(scenario, members, curve_batches, path_of, timeline,
                             export_group_name(reg, myg))
            exported.append((export_group_name(reg, myg), myg, fit))
        ages: dict[int, list] = {}
        for g, tot in members:
            ages.setdefault(g.moves.age_group, []).append((g, tot))
        for age_group, parts in sorted(ages.items()):
            rows.append(_row(reg, myg, age_group, parts, fit))
    return rows, exported


def _row(reg, myg, age_group, parts, fit: FitResult) -> dict:
    weights = np.array([tot.weight_sum for _, tot in parts])
    key = parts[0][0].moves
    moves_row = dict(key.row)
    row = {**moves_row, "regClassID": reg, "modelYearGroupID": myg, "ageGroupID": age_group,
           "polProcessID": 112, "tvvEquation": fit.hyperbola,
           "leakEquation": key.leak_share, "leakFraction": float(moves_row["leakFraction"])}
    for column, attribute in MOVES_OWN.items():
        mean = float(np.dot(weights, [tot.mean(attribute) for _, tot in parts]) / weights.sum())
        own = float(moves_row[column])
        row[column] = own if abs(mean - own) <= SAME_RELATIVE * max(abs(own), 1.0) else mean
    return row


def pooled_fit(scenario, members, curve_batches, path_of, timeline, name: str) -> FitResult:
    """Return the run's kind of fit of several groups' pooled curve (module docstring)."""
    weights = np.array([tot.weight_sum for _, tot in members])

    def mean(attribute):
        return float(np.dot(weights, [tot.mean(attribute) for _, tot in members])
                     / weights.sum())

    k_bar = mean("canister_g")
    vehicle = AverageVehicle(headspace_gal=mean("headspace_gal"), average_capacity_g=k_bar,
                             backpurge_fraction=mean("backpurge_fraction"),
                             rvp_psi=mean("rvp_psi"), ethanol_pct=mean("ethanol_pct"))
    path = path_of(vehicle)
    grid = curve_grid(max(tot.max_effective_capacity_g for _, tot in members),
                      scenario.analysis.curve_max_tvg_g, scenario.analysis.curve_points)
    points = np.concatenate([grid, path["x_start_g"], path["load_g"]])
    which = scenario.analysis.fit_curve
    pooled = sum(w * group_curves(curve_batches(g.name), points, k_bar)[which]
                 for w, (g, _) in zip(weights, members)) / weights.sum()
    target = PathTarget(path, timeline.step_day, timeline.n_days,
                        daily_vented(path, TabulatedCurve(points, pooled), timeline))
    published = PUBLISHED_CURVES.get(members[0][0].published_curve or "")
    return fit_hyperbola(grid, pooled[: len(grid)], capacity_g=k_bar, path=target,
                         c=fixed_c(published), name=name)
