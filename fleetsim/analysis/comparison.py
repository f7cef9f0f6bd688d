"""Per-vehicle versus aggregate method, per group and day (report IV.b, last paragraph)."""

from __future__ import annotations

import numpy as np
import pandas as pd

#: fleet_hourly method -> comparison column stem. The ``-fleetsim`` methods exist in runs with
#: ``[aggregate] convention = "moves"``: the same methods under fleetsim's own convention.
METHOD_COLUMNS = {
    "per-vehicle": "per_vehicle",
    "aggregate": "aggregate",
    "aggregate-fit": "aggregate_fit",
    "aggregate-published": "aggregate_published",
    "aggregate-fleetsim": "aggregate_fleetsim",
    "aggregate-fit-fleetsim": "aggregate_fit_fleetsim",
    "aggregate-published-fleetsim": "aggregate_published_fleetsim",
}
BAND_METHODS = ("per-vehicle", "aggregate", "aggregate-fit", "aggregate-published")


def compare(fleet_hourly: pd.DataFrame, bands: dict | None = None) -> pd.DataFrame:
    """Daily TVV per vehicle of each method, and the aggregate methods' differences.

    Parameters
    ----------
    fleet_hourly : pandas.DataFrame
        Rows of ``fleet_hourly.parquet`` (method, group, day, tvv_g, ...).
    bands : dict of group -> :class:`fleetsim.analysis.bootstrap.Bands`, optional
        Bootstrap bands of the daily TVV per method (NaN columns without them).

    Returns
    -------
    pandas.DataFrame
        One row per group and day, columns of the ``comparison`` schema.
    """
    daily = (fleet_hourly.groupby(["group", "day", "method"], sort=False)["tvv_g"].sum()
             .unstack("method"))
    out = pd.DataFrame(index=daily.index)
    for method, stem in METHOD_COLUMNS.items():
        out[f"{stem}_tvv_g"] = daily[method] if method in daily else np.nan
    pv = out["per_vehicle_tvv_g"]
    with np.errstate(invalid="ignore", divide="ignore"):
        out["diff_g"] = out["aggregate_tvv_g"] - pv
        out["rel_diff"] = np.where(pv > 0, out["diff_g"] / pv, np.nan)
        out["fit_diff_g"] = out["aggregate_fit_tvv_g"] - pv
        out["fit_rel_diff"] = np.where(pv > 0, out["fit_diff_g"] / pv, np.nan)
    for method in BAND_METHODS:
        stem = METHOD_COLUMNS[method]
        for i, q in enumerate(("p05", "p95")):
            col = np.full(len(out), np.nan)
            for group, band in (bands or {}).items():
                if method in band.daily:
                    rows = out.index.get_level_values("group") == group
                    days = out.index.get_level_values("day")[rows].to_numpy()
                    col[rows] = band.daily[method][i][days - 1]
            out[f"{stem}_tvv_{q}_g"] = col
    return out.reset_index()
