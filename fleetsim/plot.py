"""Figures of a run folder (PNGs in ``figures/``), like the report's Figures 12 and 19–25."""

from __future__ import annotations

import contextlib
import contextvars
import io
import os
import textwrap
import uuid
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display is needed or assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from matplotlib import ticker, transforms  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402

from fleetsim.config import WHOLE_FLEET  # noqa: E402
from fleetsim.errors import FleetsimInputError  # noqa: E402
from fleetsim.figures import (  # noqa: E402
    DEFAULT_DPI,
    FIGURE_TABLES,
    FigureOutput,
    bad_model_year_day,
)
from fleetsim.io.folders import note_left  # noqa: E402
from fleetsim.io.writer import rewrite  # noqa: E402
from fleetsim.moves.fleet import is_model_year_group, split_model_year_group  # noqa: E402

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


#: At most this many group panels per figure (a MOVES fleet has ~40 model years): an even
#: spread of the groups, so a figure stays readable and cheap.
MAX_PANELS = 9


def _spread(groups: list, limit: int = MAX_PANELS) -> list:
    """The groups drawn: the whole fleet's first, then an even spread of the rest."""
    first = [g for g in groups if g == WHOLE_FLEET]
    rest = [g for g in groups if g != WHOLE_FLEET]
    limit -= len(first)
    if len(rest) <= limit:
        return first + rest
    picks = np.unique(np.linspace(0, len(rest) - 1, limit).round().astype(int))
    return first + [rest[i] for i in picks]


def _groups(table: pd.DataFrame) -> list:
    """A table's groups in the order they first appear (a hash table's pass over the column,
    not a Python loop over its rows)."""
    return table["group"].unique().tolist()


def _drawn_note(groups: list) -> str:
    """Said in a figure's title when not every group has its panel."""
    drawn = _spread(list(groups))
    if len(drawn) == len(groups):
        return ""
    # The whole fleet's row is not one of the scenario's groups: counted apart.
    rest = [g for g in groups if g != WHOLE_FLEET]
    fleet = ", and the whole fleet" if WHOLE_FLEET in groups else ""
    shown = len([g for g in drawn if g != WHOLE_FLEET])
    return (f" ({shown} of {len(rest)} groups drawn, evenly spread{fleet}; every group: the "
            "Parquet)")


def panel_columns(n: int) -> int:
    """Panels to a row for ``n`` panels: three, or two where that leaves fewer blank panels
    (four panels are a 2 × 2 grid, not a row of three and one panel alone)."""
    if n <= 3:
        return n
    return min((3, 2), key=lambda cols: -n % cols)


def _panels(groups, height: float):
    """One panel per group (an even spread of at most MAX_PANELS), in rows of
    :func:`panel_columns`."""
    groups = _spread(list(groups))
    cols = panel_columns(len(groups))
    rows = (len(groups) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, height * rows), squeeze=False)
    for ax in list(axes.flat)[len(groups):]:
        ax.set_visible(False)
    return fig, list(zip(axes.flat, groups))


def _title(ax, text: str, **options) -> None:
    """A panel's title, at the top of the panel (y = 1): matplotlib's default (y unset) moves
    it clear of top tick labels these panels never have, measuring every panel to do so
    (benchmarks/README.md)."""
    ax.set_title(text, y=1.0, **options)


def draw_request(run_dir: str, names, output) -> dict:
    """Draw ``names`` of ``run_dir`` in ``output``'s formats, for a run waiting on a worker
    (:class:`fleetsim.figures.FigureWorker`): the files, the error (one line, or the
    traceback with ``FLEETSIM_DEBUG``) and the warnings, as plain data."""
    import traceback

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with figure_output(output):
                files, error = [str(p) for p in plot_run(run_dir, names)], None
        except Exception as exc:  # noqa: BLE001 - reported to the run, which raises it
            files = []
            error = (traceback.format_exc() if os.environ.get("FLEETSIM_DEBUG")
                     else f"{type(exc).__name__}: {exc}")
    return {"files": files, "error": error, "warnings": [str(w.message) for w in caught]}


def warm_up() -> None:
    """Draw and encode a throwaway figure with text, so that the fonts, the text layout and the
    PNG encoder are loaded before a run's figures are asked for (the first figure of a fresh
    process cost about 0.2 s more than the next). Reads no file, so it starts no Arrow
    threads."""
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [0, 1], label="x")
    _title(ax, "warm-up")
    ax.set_xlabel("x [g]")
    ax.legend()
    _fixed_layout(fig, 0, 0)
    fig.savefig(io.BytesIO(), dpi=30, pil_kwargs=dict(PNG_OPTIONS))
    plt.close(fig)


#: The figures' fixed margins [in], measured from what tight_layout gave every figure of the
#: bundled runs: room for the y tick labels and axis label (left), the x tick labels and axis
#: label (bottom), a panel's title (above each panel), a twin axis' labels (right) and the
#: figure's title (its top gap, then each line). Fixed, because tight_layout measured every text
#: of every panel to find these same values, a large share of a figure's time
#: (benchmarks/README.md).
MARGIN_IN = {"left": 0.75, "right": 0.15, "twin": 0.6, "bottom": 0.6, "panel_title": 0.36,
             "title_top": 0.08, "title_line": 0.22}
#: A legend under its panel (:func:`_legend_below`): its top this far [in] below the panel's
#: bottom edge, clear of the tick labels and the axis label; then a line per row of entries.
LEGEND_BELOW_IN = 0.55
LEGEND_LINE_IN = 0.15


def _legend_below(ax, handles, labels, ncol: int) -> int:
    """The legend under ``ax``, LEGEND_BELOW_IN below its bottom edge whatever its height: clear
    of the tick labels and the axis label, and of every curve. Returns its rows of entries, the
    room :func:`_save` keeps free for it."""
    below = transforms.offset_copy(ax.transAxes, fig=ax.figure, y=-LEGEND_BELOW_IN,
                                   units="inches")
    ax.legend(handles, labels, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.0),
              bbox_transform=below, ncol=ncol, frameon=False)
    return -(-len(labels) // ncol)


def _fixed_layout(fig, title_lines: int, legend_rows: int) -> None:
    """Place the grid of panels by :data:`MARGIN_IN`: the same room around every panel, in
    inches, whatever the figure's size. A legend under the first row widens every gap between
    rows (as tight_layout did), or the bottom margin of a figure of one row."""
    m = MARGIN_IN
    width, height = fig.get_size_inches()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    twin = m["twin"] if any(ax.yaxis.get_label_position() == "right" for ax in fig.axes) else 0
    # A legend under the first row: its offset, its rows, and a tenth of an inch of air.
    below = LEGEND_BELOW_IN + LEGEND_LINE_IN * legend_rows + 0.1 if legend_rows else 0.0
    top = m["panel_title"] + (m["title_top"] + m["title_line"] * title_lines
                              if title_lines else 0.0)
    bottom = max(m["bottom"], below if rows == 1 else 0.0)
    right = m["right"] + twin
    w_gap, h_gap = m["left"] + twin, max(m["bottom"], below) + m["panel_title"]
    axes_w = (width - m["left"] - right - (cols - 1) * w_gap) / cols
    axes_h = (height - top - bottom - (rows - 1) * h_gap) / rows
    fig.subplots_adjust(left=m["left"] / width, right=1.0 - right / width,
                        top=1.0 - top / height, bottom=bottom / height,
                        wspace=w_gap / axes_w, hspace=h_gap / axes_h)


#: zlib's fastest level for the PNGs: about half the encoding time of PIL's default (6), the
#: files within 15 % of its size either way (benchmarks/README.md); the pixels are the same.
PNG_OPTIONS = {"compress_level": 1}


#: At most this many intervals between the ticks of an axis matplotlib places itself
#: (``MaxNLocator``; its default, "auto", gives a panel of these figures 8 to 10): enough to
#: read a panel, and each tick is a handful of artists to make and draw (benchmarks/README.md).
TICK_BINS = 5


def _fewer_ticks(fig) -> None:
    """:data:`TICK_BINS` on every axis of ``fig`` whose ticks matplotlib places (not those a
    figure sets, such as the days, nor a logarithmic axis), insets included."""
    for ax in [a for parent in fig.axes for a in (parent, *parent.child_axes)]:
        for axis in (ax.xaxis, ax.yaxis):
            locator = axis.get_major_locator()
            if isinstance(locator, ticker.MaxNLocator):
                # No step of 2.5: it would write one more decimal (0.025 …) than the
                # labels the layout's margins were measured for.
                locator.set_params(nbins=TICK_BINS, steps=[1, 2, 5, 10])


def _save(fig, path: Path, title: str | None = None, legend_rows: int = 0) -> None:
    """Lay the figure out (:func:`_fixed_layout`), its title at the top, and write it."""
    _fewer_ticks(fig)
    lines = 0
    if title:
        # Wrapped to the figure's width, so a one-panel figure shows its whole title.
        text = textwrap.fill(title, max(30, int(fig.get_figwidth() * 11)))
        lines = text.count("\n") + 1
        fig.suptitle(text, fontsize=11, y=1.0 - MARGIN_IN["title_top"] / fig.get_figheight(),
                     va="top")
    _fixed_layout(fig, lines, legend_rows)
    _write(fig, path)


#: The output of the figures being drawn (:func:`figure_output`).
_OUTPUT: contextvars.ContextVar[FigureOutput] = contextvars.ContextVar(
    "fleetsim_figure_output", default=FigureOutput())  # noqa: B039 - frozen, never mutated


@contextlib.contextmanager
def figure_output(output: FigureOutput | None):
    """Draw the figures of the block in ``output``'s formats and resolution."""
    token = _OUTPUT.set(output or FigureOutput())
    try:
        yield
    finally:
        _OUTPUT.reset(token)


def _write(fig, path: Path) -> None:
    """The figure in each format of the drawing's :class:`FigureOutput` (a PNG at its
    resolution, :data:`PNG_OPTIONS`), then closed.

    Each file is written beside its name and renamed in: a figure is whole or absent, and a
    link at its name is replaced, never written through."""
    output = _OUTPUT.get()
    try:
        for target in output.files(path):
            tmp = target.with_name(f".{target.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}")
            try:
                fmt = target.suffix[1:]
                options = dict(dpi=output.dpi or DEFAULT_DPI, pil_kwargs=dict(PNG_OPTIONS)) \
                    if fmt == "png" else {}
                if fmt == "svg":
                    options["metadata"] = {"Date": None}  # the same figure, the same bytes
                if fmt == "pdf":
                    options["metadata"] = {"CreationDate": None}
                fig.savefig(tmp, format=fmt, **options)
                os.replace(tmp, target)
            finally:
                tmp.unlink(missing_ok=True)
    finally:
        plt.close(fig)


#: Drawing order: the curves, then the fits on top of them (dashed, so the curve they fit
#: shows through: a fit that matches its curve is still seen).
_ORDER = ("simulated", "published", "normalized", "weighted", "fit-slope1", "fit")


def _draw_curves(ax, sub: pd.DataFrame, published: str | None, limit: float | None = None):
    for source in _ORDER:
        style = dict(STYLE[source])
        part = sub[sub["source"] == source]
        if limit is not None:
            part = part[part["tvg_g"] <= limit]
        if source == "simulated":
            part = part[part["weight_share"] >= 0.5]
        if source == "published" and published:
            style["label"] = f"published set {published}"
        if not len(part):
            continue
        if "tvv_p05_g" in part and part["tvv_p05_g"].notna().any():
            ax.fill_between(part["tvg_g"], part["tvv_p05_g"], part["tvv_p95_g"],
                            color=style["color"], alpha=0.25, lw=0, zorder=1,
                            label=f"{source}: bootstrap 5–95 %")
        ax.plot(part["tvg_g"], part["tvv_g"], zorder=2 + _ORDER.index(source), **style)


def plot_curves(curves: pd.DataFrame, path: Path, published: dict | None = None,
                capacity: dict | None = None) -> None:
    """Each group's curves, with a zoomed panel of the knee (up to 2.5 K̄) where the
    simulated points lie.

    The zoom sits in the upper left, which the curves never reach on the default grid: from
    0.48 of the grid on every vehicle vents (the grid runs to at least 2.5 f·K), so the curve
    there is at most 0.48 of its final height. The legend goes under the first panel, clear of
    both."""
    fig, panels = _panels(_groups(curves), 5.2)
    for ax, group in panels:
        sub = curves[curves["group"] == group]
        name = (published or {}).get(group)
        _draw_curves(ax, sub, name)
        k_bar = (capacity or {}).get(group)
        if k_bar:
            inset = ax.inset_axes([0.07, 0.55, 0.4, 0.4])
            _draw_curves(inset, sub, name, limit=2.5 * k_bar)
            inset.set_xlim(0, 2.5 * k_bar)
            _title(inset, f"knee, to 2.5 K̄ = {2.5 * k_bar:.0f} g", fontsize=7)
            inset.tick_params(labelsize=7)
            inset.grid(alpha=0.3)
        # One legend serves every panel, so each names its own published set.
        _title(ax, f"{group} (published set {name})" if name else group)
        ax.set_xlabel("cumulative TVG [g]")
        ax.set_ylabel("cumulative TVV [g]")
        ax.grid(alpha=0.3)
    handles, labels = panels[0][0].get_legend_handles_labels()
    if len(panels) > 1:  # the legend serves every panel: each title names its published set
        labels = ["published set (named in each title)" if label.startswith("published set")
                  else label for label in labels]
    rows = _legend_below(panels[0][0], handles, labels, ncol=2)
    _save(fig, path, "TVG–TVV curves by group", rows)


def plot_normalized(curves: pd.DataFrame, fractions: pd.DataFrame, capacity: dict, path: Path,
                    per_group: int = 30) -> None:
    """TVV/TVG against TVG/K̄, each vehicle's ``1 − f/x`` and the group average (Figures 19–23)."""
    fig, panels = _panels(_groups(curves), 4.0)
    drawn = []  # the panels with curves: the legend goes on the first
    for ax, group in panels:
        k_bar = capacity[group]
        if not k_bar > 0:  # no canister (MOVES' model years 1950–1970): TVV = TVG throughout
            ax.text(0.5, 0.5, "no canister (K̄ = 0 g):\nTVV = TVG", ha="center", va="center",
                    transform=ax.transAxes)
            _title(ax, f"{group} (K̄ = 0 g)")
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        mean = curves[(curves["group"] == group) & (curves["source"] == "normalized")]
        x = mean["tvg_g"].to_numpy() / k_bar
        mine = fractions.loc[fractions["group"] == group, "capacity_fraction"].head(per_group)
        with np.errstate(divide="ignore", invalid="ignore"):
            # Every vehicle's curve in one collection: one artist a panel, not one a vehicle,
            # cheaper to draw and the same picture (benchmarks/README.md).
            each = np.maximum(0.0, 1.0 - mine.to_numpy()[:, None] / x[None, 1:])
            ax.add_collection(LineCollection(
                np.stack(np.broadcast_arrays(x[None, 1:], each), axis=-1), colors="0.7",
                linewidths=0.7))
            y = np.where(x > 0, mean["tvv_g"].to_numpy() / mean["tvg_g"].to_numpy(), 0.0)
        ax.plot(x, y, color="tab:green", lw=2.2, label="average (VI)")
        drawn.append(ax)
        _title(ax, f"{group} (K̄ = {k_bar:.1f} g)")
        ax.set_xlabel("TVG / theoretical capacity")
        ax.set_ylabel("TVV / TVG")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    if drawn:
        drawn[0].legend(fontsize=7, loc="lower right")
    _save(fig, path, "Normalised non-ideal curves: each vehicle (grey) and the group average")


def plot_daily(comparison_hourly: pd.DataFrame, path: Path,
               comparison: pd.DataFrame | None = None) -> None:
    """Daily TVV per vehicle by method. Where the methods differ by more than 20× (a published
    set far from the fleet), the axis is logarithmic so every bar can still be read. With
    per-vehicle activity a line gives the share of the group's vehicles that drove each day:
    the gap between the methods grows as fewer cars drive. One legend, under the first panel,
    serves every panel (inside, the share line crossed it)."""
    daily = comparison_hourly.groupby(["group", "day", "method"], sort=False)["tvv_g"].sum()
    fig, panels = _panels(_groups(comparison_hourly), 3.8)
    first_share = None  # the first panel's share axis: its line joins the legend
    for ax, group in panels:
        table = daily[group].unstack("method")
        methods = [m for m in METHOD_COLORS if m in table]
        width = 0.8 / len(methods)
        bands = _daily_bands(comparison, group, table.index)
        for i, m in enumerate(methods):
            x = table.index.to_numpy() + (i - (len(methods) - 1) / 2) * width
            _bars(ax, x, table[m].to_numpy(), width, METHOD_COLORS[m], m)
            err = bands.get(m)
            if err is not None:  # 5–95 % bootstrap band as an error bar on the estimate
                err = np.clip(np.vstack([table[m] - err[0], err[1] - table[m]]), 0.0, None)
                ax.errorbar(x, table[m], yerr=err, fmt="none", ecolor="0.2", elinewidth=0.8,
                            capsize=2)
        positive = table[methods].to_numpy()
        positive = positive[positive > 0]
        if len(positive) and positive.max() > 20 * np.median(positive):
            ax.set_yscale("symlog", linthresh=max(float(positive.min()), 1e-3))
            ax.set_ylabel("TVV per vehicle [g/day], log scale")
        else:
            ax.set_ylabel("TVV per vehicle [g/day]")
        _title(ax, group)
        ax.set_xlabel("day")
        ax.set_xticks(table.index)
        ax.grid(alpha=0.3, axis="y")
        if comparison is not None and comparison["drove_share"].notna().any():
            mine = comparison[comparison.group == group]
            share = ax.twinx()
            share.plot(mine.day, 100 * mine.drove_share, "k.-", lw=1, label="drove that day")
            share.set_ylim(0, 100)
            share.set_ylabel("vehicles that drove [%]")
            if first_share is None:
                first_share = share
    first = panels[0][0]
    handles, labels = first.get_legend_handles_labels()
    if first_share is not None:
        more = first_share.get_legend_handles_labels()
        handles, labels = handles + more[0], labels + more[1]
    rows = _legend_below(first, handles, labels, ncol=3)
    groups = _groups(comparison_hourly)
    _save(fig, path, "Daily vented mass: every vehicle simulated vs the aggregate method"
          + (", bars with their 5–95 % bootstrap bands" if comparison is not None and comparison[
              "per_vehicle_tvv_p05_g"].notna().any() else "") + _drawn_note(groups), rows)


def _bars(ax, x, height, width: float, color, label: str) -> None:
    """Bars from 0 to ``height`` centred on ``x``, as one collection: the picture of
    ``ax.bar``, which makes an artist of every bar (most of a many-panel figure's cost,
    benchmarks/README.md). Bars of no finite height are left out, as ``ax.bar`` draws none."""
    keep = np.isfinite(height)
    left, right, top = x[keep] - width / 2, x[keep] + width / 2, height[keep]
    bottom = np.zeros_like(top)
    # Each bar's corners in order (bars × 4 × xy): bottom left, top left, top right, bottom right.
    corners = np.stack([np.column_stack(xy) for xy in ((left, bottom), (left, top),
                                                       (right, top), (right, bottom))], axis=1)
    bars = PolyCollection(corners, facecolors=color, edgecolors="none", label=label)
    bars.sticky_edges.y.append(0.0)  # as ax.bar's: the axis starts at 0, no margin below
    ax.add_collection(bars)
    ax.autoscale_view()


def _daily_bands(comparison, group, days) -> dict:
    """method -> (2, n_days) 5–95 % band of a group's daily TVV, where the run has one."""
    if comparison is None:
        return {}
    mine = comparison[comparison.group == group].set_index("day").reindex(days)
    out = {}
    for method, stem in (("per-vehicle", "per_vehicle"), ("aggregate", "aggregate"),
                         ("aggregate-fit", "aggregate_fit"),
                         ("aggregate-published", "aggregate_published")):
        lo, hi = mine.get(f"{stem}_tvv_p05_g"), mine.get(f"{stem}_tvv_p95_g")
        if lo is not None and lo.notna().all():
            out[method] = np.vstack([lo.to_numpy(), hi.to_numpy()])
    return out


def plot_traces(traces: pd.DataFrame, path: Path, per_group: int = 8) -> None:
    """Canister loads of a few traced vehicles; each one's f·K is the dotted line of its own
    colour, and the legend names the vehicle and its f·K."""
    fig, panels = _panels(_groups(traces), 3.8)
    colours = plt.get_cmap("tab10").colors
    for ax, group in panels:
        sub = traces[traces["group"] == group]
        capacities, drawn = [], []
        for i, (vid, part) in enumerate(sub.groupby("vehicle_id", sort=False)):
            if i >= per_group:
                break
            capacities.append(part["effective_capacity_g"].iloc[0])
            drawn.append(colours[i % 10])
            ax.plot(part["hour"], part["load_g"], lw=1, color=drawn[-1],
                    label=f"{vid}: f·K {capacities[-1]:.0f} g")
        # Every f·K across the whole panel (as axhline draws each), in one collection.
        ax.hlines(capacities, 0.0, 1.0, transform=ax.get_yaxis_transform(), colors=drawn,
                  lw=0.8, linestyles=":")
        ax.legend(fontsize=6, ncol=2, loc="lower right")
        _title(ax, f"{group}: canister load (dotted: f·K)")
        ax.set_xlabel("hour of the run")
        ax.set_ylabel("load [g]")
        ax.grid(alpha=0.3)
    _save(fig, path)


def _read_parquet(path: Path) -> pd.DataFrame:
    """A small Parquet table, read on this thread only: Arrow's thread pools, which
    ``pandas.read_parquet`` starts, gain nothing on tables this small."""
    table = pq.ParquetFile(path, pre_buffer=False).read(use_threads=False)
    return table.to_pandas(use_threads=False)


def _read(run_dir: Path, name: str, reader=_read_parquet, **options) -> pd.DataFrame:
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


#: ``model_year_day`` (``fleetsim plot --model-year-day``): the run's last day, every day, or a
#: day's number (1 = the first).
MODEL_YEAR_DAYS = ("last", "all")


def model_year_days(days, choice="last") -> list[int]:
    """The days ``model_years.png`` draws: the last of ``days`` (a multiday soak's fullest),
    every one (``"all"``), or the one given; one line naming the option otherwise."""
    days = sorted(int(d) for d in set(days))
    if choice == "last":
        return days[-1:]
    if choice == "all":
        return days
    if isinstance(choice, bool) or not isinstance(choice, int | np.integer) or choice not in days:
        raise bad_model_year_day(choice, days[-1])
    return [int(choice)]


def plot_model_years(comparison: pd.DataFrame, path: Path, day="last") -> bool:
    """Per model year of each MOVES fleet, on the chosen day (:func:`model_year_days`: by
    default the run's last, a multiday soak's fullest; ``"all"``: a panel a day, on one scale):
    every vehicle simulated against MOVES' own method on MOVES' curves and the aggregate on the
    fitted curves (TVV per vehicle), with their 5–95 % bootstrap bands as error bars where the
    run has them."""
    mine = comparison[comparison.group.map(is_model_year_group)]
    if mine.empty:
        return False
    days = model_year_days(mine.day, day)
    of = {g: split_model_year_group(g) for g in mine.group.unique()}  # group -> (fleet, year)
    fleets = sorted({fleet for fleet, _ in of.values()})
    cols = min(len(days), 3)
    rows_per_fleet = -(-len(days) // cols)
    fig, axes = plt.subplots(len(fleets) * rows_per_fleet, cols,
                             figsize=(9.0 if cols == 1 else 4.6 * cols,
                                      3.6 * len(fleets) * rows_per_fleet),
                             squeeze=False, sharey=len(days) > 1)
    for f, fleet in enumerate(fleets):
        for i, d in enumerate(days):
            ax = axes[f * rows_per_fleet + i // cols, i % cols]
            part = mine[(mine.day == d) & mine.group.map(lambda g, fleet=fleet: of[g][0] == fleet)]
            _model_year_panel(ax, part.set_index("group"), of, fleet, d)
        for i in range(len(days), rows_per_fleet * cols):  # no empty panel
            axes[f * rows_per_fleet + i // cols, i % cols].set_visible(False)
    rows = 0
    if len(days) == 1:
        for ax in axes[:, 0]:
            ax.legend(fontsize=8)
    else:  # one legend for every panel, under the first, clear of the data
        rows = _legend_below(axes[0, 0], *axes[0, 0].get_legend_handles_labels(), ncol=1)
    _save(fig, path, legend_rows=rows)
    return True


def _model_year_panel(ax, part: pd.DataFrame, of: dict, fleet: str, day: int) -> None:
    series = (("per_vehicle", "o-", "tab:blue", "every vehicle simulated"),
              ("aggregate_published", "s--", "0.3", "MOVES' method on MOVES' curves"),
              ("aggregate_fit", "^:", "tab:red", "aggregate on fleetsim's fitted curves"))
    years = np.array([of[g][1] for g in part.index])
    order = np.argsort(years)
    banded = False
    for stem, style, colour, label in series:
        y = part[f"{stem}_tvv_g"].to_numpy()[order]
        if not np.isfinite(y).any():
            continue  # aggregate-fit with [analysis] fits = false
        lo_col, hi_col = f"{stem}_tvv_p05_g", f"{stem}_tvv_p95_g"
        if lo_col in part and part[lo_col].notna().any():
            lo, hi = part[lo_col].to_numpy()[order], part[hi_col].to_numpy()[order]
            ax.errorbar(years[order], y, yerr=[np.maximum(y - lo, 0), np.maximum(hi - y, 0)],
                        fmt=style, color=colour, ms=3, capsize=2, lw=1, label=label)
            banded = True
        else:
            ax.plot(years[order], y, style, color=colour, ms=3, label=label)
    bands = ", bars: 5–95 % bootstrap bands" if banded else ""
    _title(ax, f"{fleet}: TVV by model year on day {day}{bands}", loc="left", fontsize=10)
    ax.set_xlabel("model year")
    ax.set_ylabel(f"TVV per vehicle on day {day} [g]")
    ax.grid(alpha=0.3)


def _fig_curves(t: dict, path: Path) -> bool:
    fits = t["fits"]
    published = dict(zip(fits.loc[fits.kind == "published", "group"],
                         fits.loc[fits.kind == "published", "curve_name"]))
    plot_curves(t["curves"], path, published, _capacity(t))
    return True


def _fig_normalized(t: dict, path: Path) -> bool:
    first = t["traces"].drop_duplicates(["group", "vehicle_id"])[["group", "capacity_fraction"]]
    plot_normalized(t["curves"], first, _capacity(t), path)
    return True


def _fig_daily(t: dict, path: Path) -> bool:
    plot_daily(t["fleet_hourly"], path, t["comparison"])
    return True


def _fig_traces(t: dict, path: Path) -> bool:
    if not len(t["traces"]):
        return False
    plot_traces(t["traces"], path)
    return True


def _capacity(t: dict) -> dict:
    """Each group's K̄ [g]: its average vehicle's under fleetsim's convention (the one the
    normalized curve converts back with)."""
    av = t["average_vehicles"]
    own = av[av.convention == "fleetsim"]
    return dict(zip(own["group"], own["canister_g"]))


#: Every figure of a run: its file name (``figures/NAME.png``), the small tables it reads, and
#: the function that draws it (False: nothing to draw for this run).
FIGURES = {name: (FIGURE_TABLES[name], draw) for name, draw in {
    "tvg_tvv_curves": _fig_curves,
    "normalized_curves": _fig_normalized,
    "daily_tvv_by_method": _fig_daily,
    "load_traces": _fig_traces,
    # the day(s) the figure output asks for (``--model-year-day``)
    "model_years": lambda t, path: plot_model_years(t["comparison"], path,
                                                    _OUTPUT.get().model_year_day),
}.items()}
_TABLE_FILES = {"curves": "curves.parquet", "fits": "fits.parquet",
                "average_vehicles": "average_vehicles.parquet",
                "fleet_hourly": "fleet_hourly.parquet",
                "comparison": "comparison.parquet", "traces": "traces.parquet"}


def plot_run(run_dir, names=None) -> list[Path]:
    """Draw the figures of a run's tables into ``run_dir/figures``; return the files.

    The run draws into its partial folder, and ``fleetsim plot`` into the new version of the
    run folder (:func:`replot`); neither touches the manifest (its commit lists the figures).
    ``names`` picks some of :data:`FIGURES` (default: all). Reads only the small tables
    (curves, fits, fleet_hourly, comparison, traces, average_vehicles), never the per-vehicle
    files, so its memory does not grow with the fleet; all are read before anything is written,
    so a folder that is not a run gets no ``figures/``. The day(s) ``model_years`` draws are
    the :class:`FigureOutput`'s ``model_year_day`` (:func:`model_year_days`).
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FleetsimInputError(f"RUN_DIR: {run_dir} is not a folder")
    names = list(FIGURES) if names is None else list(names)
    needed = dict.fromkeys(t for name in names for t in FIGURES[name][0])
    tables = {t: _read(run_dir, _TABLE_FILES[t], pd.read_csv if _TABLE_FILES[t].endswith(".csv")
                       else _read_parquet) for t in needed}
    out = run_dir / "figures"
    if out.is_symlink():
        raise FleetsimInputError(f"RUN_DIR: {out} is a link; fleetsim writes only into folders "
                                 "it made")
    if "model_years" in names:  # the day asked for, checked before any figure is drawn
        model_year_days(tables["comparison"].day, _OUTPUT.get().model_year_day)
    out.mkdir(exist_ok=True)
    return [file for name in names if FIGURES[name][1](tables, out / f"{name}.png")
            for file in _OUTPUT.get().files(out / f"{name}.png")]


def replot(run_dir, output: FigureOutput | None = None) -> list[Path]:
    """``fleetsim plot``: redraw every figure of a finished run folder; return the files.

    The folder is replaced as a run's ``--force`` replaces it (:func:`fleetsim.io.writer.rewrite`):
    it must be a run folder exactly as fleetsim wrote it, no run may be writing it, and the new
    version (its tables, the new figures and a manifest listing exactly those) is moved into
    place whole, so an interrupted or failed plot leaves the folder as it was.
    """
    writer, manifest = rewrite(run_dir)
    try:
        with figure_output(output):
            drawn = plot_run(writer.tmp, None)
        writer.commit(manifest)
    except BaseException as exc:
        note_left(exc, writer.abort())
        if isinstance(exc, OSError) and not isinstance(exc, FleetsimInputError):
            raise writer.os_error(exc) from None
        raise
    return [writer.out_dir / p.relative_to(writer.tmp) for p in drawn]
