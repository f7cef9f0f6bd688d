"""Bootstrap bands: how uncertain a fleet's curves and daily TVV are, given its vehicles.

Section VI's curves rest on 15 and 23 tests and nobody reports their uncertainty. With
``[analysis] bootstrap = N`` fleetsim resamples each group's vehicles N times with replacement
(each keeping its weight) and recomputes, from the per-vehicle table it already wrote (no
re-simulation):

* the ``weighted`` (IV.a) and ``normalized`` (VI) curves on the grid;
* the per-vehicle method's daily TVV per vehicle (each vehicle's own daily rows);
* the aggregate methods' daily TVV: the resample's own average vehicle and X path, on the
  resample's weighted curve (``aggregate``), on a refit hyperbola (``aggregate-fit``, refit from
  the point fit) and on the published set (``aggregate-published``).

The 5 % and 95 % quantiles of the N replicates are the band (percentile bootstrap). Draws come from
``SeedSequence(seed, spawn_key=(BOOTSTRAP_KEY, group))``: the same scenario gives the same bands.
Memory is that of the group's per-vehicle columns (about 100 bytes a vehicle-day).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fleetsim.aggregate import AverageVehicle, daily_vented
from fleetsim.analysis.curves import group_batches
from fleetsim.analysis.fit import PathTarget, fit_hyperbola

BOOTSTRAP_KEY = 0xB007  # spawn-key namespace: never collides with the fleet's (group, block)
QUANTILES = (5.0, 95.0)
_COLUMNS = ["weight", "effective_capacity_g", "capacity_fraction", "canister_g",
            "headspace_gal", "backpurge_fraction", "rvp_psi", "ethanol_pct"]


class SortedThresholds:
    """One group's thresholds sorted once; weighted threshold sums of any resample in O(n)."""

    def __init__(self, thresholds: np.ndarray):
        self.order = np.argsort(thresholds, kind="stable")
        self.sorted = thresholds[self.order]

    def curve(self, points: np.ndarray, weights: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """``Σ w·max(0, p/scale − t) / Σ w`` at each point (the IV.a / VI averages)."""
        w = weights[self.order]
        cw, cwt = np.cumsum(w), np.cumsum(w * self.sorted)
        x = np.asarray(points, dtype=float) / scale
        i = np.searchsorted(self.sorted, x, side="left")  # items with t < x
        below = np.where(i > 0, cw[np.maximum(i - 1, 0)], 0.0)
        below_t = np.where(i > 0, cwt[np.maximum(i - 1, 0)], 0.0)
        return np.maximum(0.0, x * below - below_t) / cw[-1]


@dataclass
class Bands:
    """5–95 % bands of one group: ``curves[name]`` (2, n_grid); ``daily[method]`` (2, n_days)."""

    curves: dict[str, np.ndarray]
    daily: dict[str, np.ndarray]


def read_group(vehicle_files, daily_files, group: str, n_days: int):
    """The group's per-vehicle columns and its (n_vehicles, n_days) daily TVV."""
    parts = list(group_batches(vehicle_files, group, _COLUMNS))
    columns = {c: np.concatenate([p[c] for p in parts]) for c in _COLUMNS}
    tvv = np.concatenate([p["tvv_g"] for p in group_batches(daily_files, group, ["tvv_g"])])
    return columns, tvv.reshape(-1, n_days)


def bootstrap_group(*, seed: int, group_index: int, n_boot: int, columns: dict,
                    daily_tvv: np.ndarray, grid: np.ndarray, average_capacity_g: float | None,
                    paths, timeline, main_fit,
                    fit_points: str, published=None, published_capacity_g: float | None = None
                    ) -> Bands:
    """Bands for one group (see the module docstring).

    ``paths(vehicle)`` gives the aggregate's X path of an average vehicle (the run's convention);
    ``average_capacity_g`` is the group's fixed K̄, or None to take each resample's mean.
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(BOOTSTRAP_KEY,
                                                                        group_index)))
    w = columns["weight"]
    n = len(w)
    capacity = SortedThresholds(columns["effective_capacity_g"])
    fraction = SortedThresholds(columns["capacity_fraction"])
    curve_reps = {"weighted": [], "normalized": []}
    daily_reps = {m: [] for m in ("per-vehicle", "aggregate", "aggregate-fit",
                                  "aggregate-published")}
    for _ in range(n_boot):
        counts = np.bincount(rng.integers(0, n, n), minlength=n).astype(float)
        wc = w * counts
        total = wc.sum()
        if total <= 0:
            continue

        def mean(col, wc=wc, total=total):
            return float(np.dot(wc, columns[col]) / total)

        k_bar = average_capacity_g or mean("canister_g")
        vehicle = AverageVehicle(mean("headspace_gal"), k_bar, mean("backpurge_fraction"),
                                 mean("rvp_psi"), mean("ethanol_pct"))
        curve_reps["weighted"].append(capacity.curve(grid, wc))
        curve_reps["normalized"].append(fraction.curve(grid, wc, k_bar) * k_bar)
        daily_reps["per-vehicle"].append(wc @ daily_tvv / total)
        states = paths(vehicle)

        def weighted_curve(x, wc=wc):
            return capacity.curve(np.asarray(x, dtype=float), wc)

        def daily(curve, states=states):
            return daily_vented(states, curve, timeline)

        target = daily(weighted_curve)
        daily_reps["aggregate"].append(target)
        points = (curve_reps["weighted"] if fit_points == "weighted"
                  else curve_reps["normalized"])[-1]
        refit = fit_hyperbola(grid, points, capacity_g=k_bar, starts=[main_fit],
                              max_nfev=300, path=PathTarget(states, timeline.step_day,
                                                            timeline.n_days, target))
        daily_reps["aggregate-fit"].append(daily(refit.hyperbola))
        if published is not None:
            pub_vehicle = dataclasses.replace(vehicle, average_capacity_g=published_capacity_g
                                              or k_bar)
            daily_reps["aggregate-published"].append(daily(published, paths(pub_vehicle)))
    q = np.asarray(QUANTILES)
    return Bands(curves={k: np.percentile(np.array(v), q, axis=0) for k, v in curve_reps.items()},
                 daily={k: np.percentile(np.array(v), q, axis=0)
                        for k, v in daily_reps.items() if v})
