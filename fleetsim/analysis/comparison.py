"""Per-vehicle versus aggregate method, per group and day (report IV.b, last paragraph)."""

from __future__ import annotations

import numpy as np
import pandas as pd


def compare(fleet_hourly: pd.DataFrame) -> pd.DataFrame:
    """Daily TVV per vehicle of each method, and the aggregate methods' differences.

    Parameters
    ----------
    fleet_hourly : pandas.DataFrame
        Rows of ``fleet_hourly.parquet`` (method, group, day, tvv_g, ...).

    Returns
    -------
    pandas.DataFrame
        One row per group and day, columns of the ``comparison`` schema.
    """
    daily = (fleet_hourly.groupby(["group", "day", "method"], sort=False)["tvv_g"].sum()
             .unstack("method"))
    out = pd.DataFrame(index=daily.index)
    out["per_vehicle_tvv_g"] = daily["per-vehicle"]
    for method, col in (("aggregate", "aggregate_tvv_g"), ("aggregate-fit", "aggregate_fit_tvv_g"),
                        ("aggregate-published", "aggregate_published_tvv_g")):
        out[col] = daily[method] if method in daily else np.nan
    pv = out["per_vehicle_tvv_g"]
    with np.errstate(invalid="ignore", divide="ignore"):
        out["diff_g"] = out["aggregate_tvv_g"] - pv
        out["rel_diff"] = np.where(pv > 0, out["diff_g"] / pv, np.nan)
        out["fit_diff_g"] = out["aggregate_fit_tvv_g"] - pv
        out["fit_rel_diff"] = np.where(pv > 0, out["fit_diff_g"] / pv, np.nan)
    return out.reset_index()
