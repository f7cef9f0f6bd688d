"""The rows of ``cumtvvcoeffs_moves.csv``: MOVES' cumTVVCoeffs keys that a run's MOVES fleets
cover, with the run's curves fitted per model-year group and its vehicles' means."""

from __future__ import annotations

import numpy as np

from fleetsim.analysis.curves import curve_grid, group_curves
from fleetsim.analysis.fit import fit_hyperbola


def moves_rows(scenario, totals, curve_batches) -> list[dict]:
    """One row per regClassID × modelYearGroupID × ageGroupID the run's MOVES fleets cover.

    The TVV equation is a hyperbola fitted to the pooled weighted curve (IV.a) of every model
    year of the model-year group; the scalar columns are the weighted means of the run's
    vehicles in the key (``leakFraction``: the share that leaked); the legacy tvvTerm columns
    and ``leakFractionIM`` are MOVES' own. ``tvvEquation`` is the fitted :class:`Hyperbola` and
    ``leakEquation`` the leak share k: :func:`fleetsim.io.moves_export.write_moves_csv` writes
    them as MOVES expressions. ``curve_batches(group)`` gives a group's curve
    columns (:func:`fleetsim.analysis.curves.group_curves`).
    """
    by_group: dict[tuple, list] = {}
    for g, tot in zip(scenario.groups, totals):
        if g.moves is not None:
            by_group.setdefault((g.moves.reg_class, g.moves.model_year_group), []).append(
                (g, tot))
    rows = []
    for (reg, myg), members in by_group.items():
        weights = np.array([tot.weight_sum for _, tot in members])
        k_bar = float(np.dot(weights, [tot.mean("canister_g") for _, tot in members])
                      / weights.sum())
        grid = curve_grid(max(tot.max_effective_capacity_g for _, tot in members),
                          scenario.analysis.curve_max_tvg_g, scenario.analysis.curve_points)
        pooled = sum(w * group_curves(curve_batches(g.name), grid, k_bar)["weighted"]
                     for w, (g, _) in zip(weights, members)) / weights.sum()
        fit = fit_hyperbola(grid, pooled, capacity_g=k_bar, name=f"moves-{reg}-{myg}")
        keys: dict[int, list] = {}
        for (g, tot), w in zip(members, weights):
            keys.setdefault(g.moves.age_group, []).append((g, tot, w))
        for age_group, parts in sorted(keys.items()):
            w = np.array([p[2] for p in parts])

            def mean(col, parts=parts, w=w):
                return float(np.dot(w, [tot.mean(col) for _, tot, _ in parts]) / w.sum())

            moves_row = dict(parts[0][0].moves.row)
            rows.append({**moves_row, "regClassID": reg, "modelYearGroupID": myg,
                         "ageGroupID": age_group, "polProcessID": 112,
                         "backPurgeFactor": mean("backpurge_fraction"),
                         "averageCanisterCapacity": mean("canister_g"),
                         "tvvEquation": fit.hyperbola,
                         "leakEquation": parts[0][0].moves.leak_share,
                         "leakFraction": mean("leaking"), "tankSize": mean("tank_gal"),
                         "tankFillFraction": mean("fill_fraction")})
    return rows
