"""Figures of a run folder (PNGs in ``figures/``), like the report's Figures 12 and 19–25."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display is needed or assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from fleetsim.errors import FleetsimInputError  # noqa: E402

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
            if "tvv_p05_g" in part and part["tvv_p05_g"].notna().any():
                ax.fill_between(part["tvg_g"], part["tvv_p05_g"], part["tvv_p95_g"],
                                color=style["color"], alpha=0.2, lw=0,
                                label=f"{source}: bootstrap 5–95 %")
        ax.set_title(group)
        ax.set_xlabel("cumulative TVG [g]")
        ax.set_ylabel("cumulative TVV [g]")
        ax.grid(alpha=0.3)
    panels[0][0].legend(fontsize=7, loc="upper left")
    _save(fig, path, "TVG–TVV curves by group")


def plot_normalized(curves: pd.DataFrame, fractions: pd.DataFrame, capacity: dict, path: Path,
                    per_group: int = 30) -> None:
    """TVV/TVG against TVG/K̄, each vehicle's ``1 − f/x`` and the group average (Figures 19–23)."""
    fig, panels = _panels(list(dict.fromkeys(curves["group"])), 4.0)
    for ax, group in panels:
        k_bar = capacity[group]
        mean = curves[(curves["group"] == group) & (curves["source"] == "normalized")]
        x = mean["tvg_g"].to_numpy() / k_bar
        mine = fractions.loc[fractions["group"] == group, "capacity_fraction"].head(per_group)
        with np.errstate(divide="ignore", invalid="ignore"):
            for f in mine:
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


def plot_traces(traces: pd.DataFrame, path: Path, per_group: int = 12) -> None:
    fig, panels = _panels(list(dict.fromkeys(traces["group"])), 3.8)
    for ax, group in panels:
        sub = traces[traces["group"] == group]
        for i, (_, part) in enumerate(sub.groupby("vehicle_id", sort=False)):
            if i >= per_group:
                break
            line, = ax.plot(part["hour"], part["load_g"], lw=1)
            ax.axhline(part["effective_capacity_g"].iloc[0], color=line.get_color(), lw=0.5,
                       ls=":")
        ax.set_title(f"{group}: canister load (dotted: f·K)")
        ax.set_xlabel("hour of the run")
        ax.set_ylabel("load [g]")
        ax.grid(alpha=0.3)
    _save(fig, path)


def _read(run_dir: Path, name: str, reader=pd.read_parquet, **options) -> pd.DataFrame:
    """A small table of the run folder, or a one-line error naming the file."""
    path = run_dir / name
    if not path.is_file():
        raise FleetsimInputError(f"RUN_DIR: {run_dir} has no {name}; is it a fleetsim run "
                                 "folder?")
    try:
        return reader(path, **options)
    except Exception as exc:  # noqa: BLE001 - a truncated or foreign file is the user's input
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FleetsimInputError(f"RUN_DIR: {path}: cannot read it ({first}); rerun the "
                                 "scenario to rewrite the folder") from None


def plot_run(run_dir) -> list[Path]:
    """Draw every figure of a run folder into ``run_dir/figures``; return the files.

    Reads only the small tables (curves, fleet_hourly, traces, cumtvvcoeffs), never the
    per-vehicle files, so its memory does not grow with the fleet.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FleetsimInputError(f"RUN_DIR: {run_dir} is not a folder")
    curves = _read(run_dir, "curves.parquet")
    coeffs = _read(run_dir, "cumtvvcoeffs.csv", pd.read_csv)
    hourly = _read(run_dir, "fleet_hourly.parquet")
    traces = _read(run_dir, "traces.parquet")
    out = run_dir / "figures"
    out.mkdir(exist_ok=True)
    files = [out / "tvg_tvv_curves.png", out / "normalized_curves.png",
             out / "daily_tvv_by_method.png", out / "load_traces.png"]
    plot_curves(curves, files[0])
    first = traces.drop_duplicates(["group", "vehicle_id"])[["group", "capacity_fraction"]]
    plot_normalized(curves, first, dict(zip(coeffs["group"], coeffs["averageCanisterCapacity"])),
                    files[1])
    plot_daily(hourly, files[2])
    if len(traces):
        plot_traces(traces, files[3])
    else:
        files.pop()
    return files
