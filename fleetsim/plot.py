"""Figures of a run folder (PNGs in ``figures/``), like the report's Figures 12 and 19–25."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display is needed or assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from fleetsim.errors import FleetsimInputError  # noqa: E402
from fleetsim.io.writer import table_files  # noqa: E402

STYLE = {
    "weighted": dict(color="tab:blue", lw=2, label="weighted vehicle curves (IV.a)"),
    "normalized": dict(color="tab:green", lw=2, label="normalised non-ideal (VI)"),
    "simulated": dict(color="0.4", lw=0, marker=".", ms=3, label="simulated point cloud (V.b)"),
    "fit": dict(color="tab:red", lw=1.5, ls="--", label="fitted hyperbola"),
    "fit-slope1": dict(color="tab:orange", lw=1, ls=":", label="fit, slope 1"),
    "published": dict(color="k", lw=1.2, ls="-.", label="published set"),
}
METHOD_COLORS = {"per-vehicle": "tab:blue", "aggregate": "tab:orange",
                 "aggregate-fit": "tab:red", "aggregate-published": "0.3"}


def _panels(groups, height: float):
    """One panel per group, three to a row."""
    cols = min(len(groups), 3)
    rows = (len(groups) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, height * rows), squeeze=False)
    for ax in list(axes.flat)[len(groups):]:
        ax.set_visible(False)
    return fig, list(zip(axes.flat, groups))


def _save(fig, path: Path, title: str | None = None) -> None:
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_curves(curves: pd.DataFrame, path: Path) -> None:
    fig, panels = _panels(list(dict.fromkeys(curves["group"])), 4.2)
    for ax, group in panels:
        sub = curves[curves["group"] == group]
        for source, style in STYLE.items():
            part = sub[sub["source"] == source]
            if source == "simulated":
                part = part[part["weight_share"] >= 0.5]
            if len(part):
                ax.plot(part["tvg_g"], part["tvv_g"], **style)
        ax.set_title(group)
        ax.set_xlabel("cumulative TVG [g]")
        ax.set_ylabel("cumulative TVV [g]")
        ax.grid(alpha=0.3)
    panels[0][0].legend(fontsize=7, loc="upper left")
    _save(fig, path, "TVG–TVV curves by group")


def plot_normalized(curves: pd.DataFrame, vehicles: pd.DataFrame, capacity: dict, path: Path,
                    per_group: int = 30) -> None:
    """TVV/TVG against TVG/K̄, each vehicle's ``1 − f/x`` and the group average (Figures 19–23)."""
    fig, panels = _panels(list(dict.fromkeys(curves["group"])), 4.0)
    for ax, group in panels:
        k_bar = capacity[group]
        mean = curves[(curves["group"] == group) & (curves["source"] == "normalized")]
        x = mean["tvg_g"].to_numpy() / k_bar
        fractions = vehicles.loc[vehicles["group"] == group, "capacity_fraction"].head(per_group)
        with np.errstate(divide="ignore", invalid="ignore"):
            for f in fractions:
                ax.plot(x[1:], np.maximum(0.0, 1.0 - f / x[1:]), color="0.7", lw=0.7)
            y = np.where(x > 0, mean["tvv_g"].to_numpy() / mean["tvg_g"].to_numpy(), 0.0)
        ax.plot(x, y, color="tab:green", lw=2.2, label="average (VI)")
        ax.set_title(f"{group} (K̄ = {k_bar:.1f} g)")
        ax.set_xlabel("TVG / theoretical capacity")
        ax.set_ylabel("TVV / TVG")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    panels[0][0].legend(fontsize=7, loc="lower right")
    _save(fig, path, "Normalised non-ideal curves: each vehicle (grey) and the group average")


def plot_daily(comparison_hourly: pd.DataFrame, path: Path) -> None:
    daily = comparison_hourly.groupby(["group", "day", "method"], sort=False)["tvv_g"].sum()
    fig, panels = _panels(list(dict.fromkeys(comparison_hourly["group"])), 3.8)
    for ax, group in panels:
        table = daily[group].unstack("method")
        methods = [m for m in METHOD_COLORS if m in table]
        width = 0.8 / len(methods)
        for i, m in enumerate(methods):
            ax.bar(table.index + (i - (len(methods) - 1) / 2) * width, table[m], width,
                   color=METHOD_COLORS[m], label=m)
        ax.set_title(group)
        ax.set_xlabel("day")
        ax.set_ylabel("TVV per vehicle [g/day]")
        ax.set_xticks(table.index)
        ax.grid(alpha=0.3, axis="y")
    panels[0][0].legend(fontsize=7)
    _save(fig, path, "Daily vented mass: every vehicle simulated vs the aggregate method")


def plot_traces(traces: pd.DataFrame, vehicles: pd.DataFrame, path: Path,
                per_group: int = 12) -> None:
    fig, panels = _panels(list(dict.fromkeys(traces["group"])), 3.8)
    capacity = vehicles.set_index("vehicle_id")["effective_capacity_g"]
    for ax, group in panels:
        sub = traces[traces["group"] == group]
        for i, (vid, part) in enumerate(sub.groupby("vehicle_id", sort=False)):
            if i >= per_group:
                break
            line, = ax.plot(part["hour"], part["load_g"], lw=1)
            ax.axhline(capacity.get(vid, np.nan), color=line.get_color(), lw=0.5, ls=":")
        ax.set_title(f"{group}: canister load (dotted: f·K)")
        ax.set_xlabel("hour of the run")
        ax.set_ylabel("load [g]")
        ax.grid(alpha=0.3)
    _save(fig, path)


def plot_run(run_dir) -> list[Path]:
    """Draw every figure of a run folder into ``run_dir/figures``; return the files."""
    run_dir = Path(run_dir)
    needed = ("curves", "fleet_hourly", "traces", "vehicles")
    for name in needed:
        if not table_files(run_dir, name):
            raise FleetsimInputError(f"RUN_DIR: {run_dir} has no {name}.parquet; "
                                     "is it a fleetsim run folder?")
    out = run_dir / "figures"
    out.mkdir(exist_ok=True)
    files = [out / "tvg_tvv_curves.png", out / "normalized_curves.png",
             out / "daily_tvv_by_method.png", out / "load_traces.png"]
    curves = pd.read_parquet(run_dir / "curves.parquet")
    plot_curves(curves, files[0])
    coeffs = pd.read_csv(run_dir / "cumtvvcoeffs.csv")
    first = pd.concat([pd.read_parquet(p, columns=["group", "capacity_fraction"]).groupby(
        "group", sort=False).head(30) for p in table_files(run_dir, "vehicles")])
    plot_normalized(curves, first, dict(zip(coeffs["group"], coeffs["averageCanisterCapacity"])),
                    files[1])
    plot_daily(pd.read_parquet(run_dir / "fleet_hourly.parquet"), files[2])
    traces = pd.read_parquet(run_dir / "traces.parquet")
    if len(traces):
        ids = [int(v) for v in traces["vehicle_id"].unique()]
        vehicles = pd.concat([pd.read_parquet(p, columns=["vehicle_id", "effective_capacity_g"],
                                              filters=[("vehicle_id", "in", ids)])
                              for p in table_files(run_dir, "vehicles")])
        plot_traces(traces, vehicles, files[3])
    else:
        files.pop()
    return files
