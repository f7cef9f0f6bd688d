"""Bootstrap bands: how uncertain a fleet's curves and daily TVV are, given its vehicles.

Section VI's curves rest on 15 and 23 tests and nobody reports their uncertainty. With
``[analysis] bootstrap = N`` fleetsim resamples each group's vehicles N times with replacement
(each keeping its weight) and recomputes, from the per-vehicle table it already wrote (no
re-simulation):

* the ``weighted`` (IV.a) and ``normalized`` (VI) curves on the grid;
* the per-vehicle method's daily TVV per vehicle (each vehicle's own daily rows);
* the aggregate methods' daily TVV: the resample's own average vehicle, through the same
  function as the estimate (``aggregate_daily``: its X path, one per soak start under
  per-vehicle activity, and MOVES' leak blend for a MOVES model year), on the resample's
  weighted curve (``aggregate``), on a refit hyperbola (``aggregate-fit``, refit from the point
  fit with the run's C and physical constraint) and on the published set
  (``aggregate-published``).

The replicates are kept (:attr:`Bands.replicates`), so a MOVES fleet's and the whole fleet's
bands come from the same resamples of every group, combined by the groups' shares (a stratified
bootstrap: each group's vehicles are resampled within the group).

The 5 % and 95 % quantiles of the N replicates are the band (percentile bootstrap). Draws come from
``SeedSequence(seed, spawn_key=(BOOTSTRAP_KEY, group))``: the same scenario gives the same bands.
Memory is that of the group's per-vehicle columns (about 100 bytes a vehicle-day).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fleetsim.aggregate import AverageVehicle, daily_vented
from fleetsim.analysis.curves import VENTS, group_batches, venting_weights
from fleetsim.analysis.fit import PathTarget, fit_hyperbola

BOOTSTRAP_KEY = 0xB007  # spawn-key namespace: never collides with the fleet's (group, block)
QUANTILES = (5.0, 95.0)
#: The attributes a resample's average vehicle averages.
_MEANS = ["canister_g", "headspace_gal", "backpurge_fraction", "rvp_psi", "ethanol_pct",
          "tank_gal", "fill_fraction"]
_COLUMNS = ["weight", "effective_capacity_g", "capacity_fraction", *_MEANS, VENTS]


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
    """5–95 % bands of one group.

    ``curves[name]`` (2, n_grid); ``daily[method]`` (2, n_days); ``replicates[method]`` (n_boot,
    n_days), the daily TVV of every resample.
    """

    curves: dict[str, np.ndarray]
    daily: dict[str, np.ndarray]
    replicates: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)


def band(replicates: np.ndarray) -> np.ndarray:
    """Return the (2, n) 5–95 % band of replicates (n_boot, n)."""
    return np.percentile(np.asarray(replicates), np.asarray(QUANTILES), axis=0)


def read_group(vehicle_files, daily_files, group: str, n_days: int):
    """Return the group's per-vehicle columns and its (n_vehicles, n_days) daily TVV."""
    parts = list(group_batches(vehicle_files, group, _COLUMNS))
    columns = {c: np.concatenate([p[c] for p in parts]) for c in _COLUMNS}
    tvv = np.concatenate([p["tvv_g"] for p in group_batches(daily_files, group, ["tvv_g"])])
    return columns, tvv.reshape(-1, n_days)


@dataclass(frozen=True)
class BootstrapGroup:
    """What :func:`bootstrap_group` resamples and how it recomputes each method.

    ``columns`` and ``daily_tvv`` are the group's vehicles (:func:`read_group`), ``grid`` the
    curves' TVG grid [g]. ``paths(vehicle)`` gives the aggregate's X path of an average
    vehicle (the run's convention, what a refit is fitted along); ``aggregate_daily(vehicle,
    curve, venting_share)`` the aggregate method's daily TVV, as the estimate computes it (the
    resample's means and curves are over its vehicles that burn the fuel, ``venting_share`` of
    its weight); ``average_capacity_g`` is the group's fixed K̄ [g], or None to take each
    resample's mean; ``c`` the fits' fixed C (default: the point fit's).
    """

    seed: int
    group_index: int
    n_boot: int
    columns: dict
    daily_tvv: np.ndarray
    grid: np.ndarray
    average_capacity_g: float | None
    paths: object
    aggregate_daily: object
    timeline: object
    main_fit: object
    fit_points: str
    published: object = None
    published_capacity_g: float | None = None
    c: float | None = None


def bootstrap_group(spec: BootstrapGroup) -> Bands:
    """Bands for one group (see the module docstring and :class:`BootstrapGroup`)."""
    seed, group_index, n_boot, columns = spec.seed, spec.group_index, spec.n_boot, spec.columns
    daily_tvv, grid, average_capacity_g = spec.daily_tvv, spec.grid, spec.average_capacity_g
    paths, aggregate_daily, timeline = spec.paths, spec.aggregate_daily, spec.timeline
    main_fit, fit_points, published = spec.main_fit, spec.fit_points, spec.published
    published_capacity_g, c = spec.published_capacity_g, spec.c
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(BOOTSTRAP_KEY,
                                                                        group_index)))
    w, vents = columns["weight"], columns[VENTS]
    n = len(w)
    capacity = SortedThresholds(columns["effective_capacity_g"])
    fraction = SortedThresholds(columns["capacity_fraction"])
    curve_reps = {"weighted": [], "normalized": []}
    daily_reps = {m: [] for m in ("per-vehicle", "aggregate", "aggregate-fit",
                                  "aggregate-published")}
    all_vent = bool(vents.all())
    # Where each attribute is known, and its values with 0 elsewhere: the same every resample.
    known = {c: np.isfinite(columns[c]) for c in _MEANS}
    filled = {c: np.where(known[c], columns[c], 0.0) for c in _MEANS}
    for _ in range(n_boot):
        total = 0.0
        while total <= 0:  # a resample of only weightless vehicles is drawn again
            counts = np.bincount(rng.integers(0, n, n), minlength=n).astype(float)
            wc = w * counts
            total = wc.sum()

        wv = wc if all_vent else venting_weights(wc, vents)
        venting_share = float(np.where(vents, wc, 0.0).sum() / total)

        def mean(col, wv=wv):
            w_known = np.where(known[col], wv, 0.0)
            if w_known.sum() <= 0:
                return float("nan")
            return float(np.dot(w_known, filled[col]) / w_known.sum())

        k_bar = average_capacity_g or mean("canister_g")
        vehicle = AverageVehicle(mean("headspace_gal"), k_bar, mean("backpurge_fraction"),
                                 mean("rvp_psi"), mean("ethanol_pct"), mean("tank_gal"),
                                 mean("fill_fraction"))
        curve_reps["weighted"].append(capacity.curve(grid, wv))
        curve_reps["normalized"].append(fraction.curve(grid, wv, k_bar) * k_bar)
        daily_reps["per-vehicle"].append(wc @ daily_tvv / total)

        def weighted_curve(x, wv=wv):
            return capacity.curve(np.asarray(x, dtype=float), wv)

        daily_reps["aggregate"].append(aggregate_daily(vehicle, weighted_curve, venting_share))
        points = (curve_reps["weighted"] if fit_points == "weighted"
                  else curve_reps["normalized"])[-1]
        if main_fit is not None:  # none with [analysis] fits = false
            states = paths(vehicle)
            target = daily_vented(states, weighted_curve, timeline)
            refit = fit_hyperbola(grid, points, capacity_g=k_bar, starts=[main_fit],
                                  max_nfev=300, c=main_fit.C if c is None else c,
                                  path=PathTarget(states, timeline.step_day, timeline.n_days,
                                                  target))
            daily_reps["aggregate-fit"].append(aggregate_daily(vehicle, refit.hyperbola,
                                                               venting_share))
        if published is not None:
            pub_vehicle = dataclasses.replace(vehicle, average_capacity_g=published_capacity_g
                                              or k_bar)
            daily_reps["aggregate-published"].append(aggregate_daily(pub_vehicle, published,
                                                                     venting_share))
    replicates = {k: np.array(v) for k, v in daily_reps.items() if v}
    return Bands(curves={k: band(v) for k, v in curve_reps.items()},
                 daily={k: band(v) for k, v in replicates.items()}, replicates=replicates)
