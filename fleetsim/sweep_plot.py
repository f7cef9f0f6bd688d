"""The sweep's own figure, ``figures/sweep.png``: the fleet's TVV per vehicle by method.

How the points are drawn follows what was swept:

* a sweep over MOVES' state zones (``environment.moves_zone.state``): a tile-grid map of the
  50 states, DC, Puerto Rico and the Virgin Islands (no map data to download), one panel per
  method for one month, one panel per month (every vehicle's TVV, each tile naming MOVES'
  method's difference from it) for several;
* one numeric key: each method against the swept value, joined by lines;
* two keys of a grid: one heatmap panel per method, the first key across, the second down;
* anything else (a categorical key, a list of points): each method's points, not joined, at the
  points' labels.

Axis labels are the keys' names with their units (``fuel.rvp_psi`` → "fuel RVP [psi]").
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from fleetsim.plot import _write, plt

METHODS = {"per_vehicle_tvv_g": "per-vehicle", "aggregate_tvv_g": "aggregate",
           "aggregate_fit_tvv_g": "aggregate-fit",
           "aggregate_published_tvv_g": "aggregate-published"}
TVV_LABEL = "TVV per vehicle over the run [g]"

#: The tile-grid map: (row, column) of each state zone MOVES ships, by its two-letter code.
TILES = {
    "AK": (0, 0), "ME": (0, 11), "VT": (1, 10), "NH": (1, 11),
    "WA": (2, 1), "ID": (2, 2), "MT": (2, 3), "ND": (2, 4), "MN": (2, 5), "IL": (2, 6),
    "WI": (2, 7), "MI": (2, 8), "NY": (2, 9), "RI": (2, 10), "MA": (2, 11),
    "OR": (3, 1), "NV": (3, 2), "WY": (3, 3), "SD": (3, 4), "IA": (3, 5), "IN": (3, 6),
    "OH": (3, 7), "PA": (3, 8), "NJ": (3, 9), "CT": (3, 10),
    "CA": (4, 1), "UT": (4, 2), "CO": (4, 3), "NE": (4, 4), "MO": (4, 5), "KY": (4, 6),
    "WV": (4, 7), "VA": (4, 8), "MD": (4, 9), "DE": (4, 10),
    "AZ": (5, 2), "NM": (5, 3), "KS": (5, 4), "AR": (5, 5), "TN": (5, 6), "NC": (5, 7),
    "SC": (5, 8), "DC": (5, 9),
    "OK": (6, 4), "LA": (6, 5), "MS": (6, 6), "AL": (6, 7), "GA": (6, 8),
    "HI": (7, 0), "TX": (7, 4), "FL": (7, 9), "PR": (7, 10), "VI": (7, 11),
}

#: A key's last word that is a unit, and how a label writes it.
UNITS = {"psi": "psi", "f": "°F", "min": "min", "g": "g", "pct": "%", "gal": "gal",
         "inhg": "inHg", "days": "days", "mph": "mph"}
#: Words a key spells short.
WORDS = {"rvp": "RVP", "max": "max", "min": "min", "moves": "MOVES"}


def key_label(column: str) -> str:
    """A swept key's name with its unit: ``fuel__rvp_psi`` → "fuel RVP [psi]"."""
    parts = [p for p in column.split("__") if p and not re.fullmatch(r"\d+", p)]
    words = " ".join(parts).replace("_", " ").split()
    unit = UNITS.get(words[-1].lower()) if len(words) > 1 else None
    if unit:
        words = words[:-1]
    text = " ".join(WORDS.get(w.lower(), w) for w in words)
    return f"{text} [{unit}]" if unit else text


def _methods(fleet: pd.DataFrame) -> dict[str, str]:
    return {c: n for c, n in METHODS.items() if c in fleet and fleet[c].notna().any()}


def plot_sweep(fleet: pd.DataFrame, keys: list[str], path: Path) -> Path:
    """Draw ``figures/sweep.png`` (see the module docstring); ``keys``: the swept columns."""
    state = next((k for k in keys if k.endswith("moves_zone__state")), None)
    month = [k for k in keys if k.endswith("moves_zone__month")]
    if state is not None and not fleet.duplicated([state, *month]).any():
        fig = _state_map(fleet, state, [k for k in keys if k != state])
    elif len(keys) == 1 and pd.api.types.is_numeric_dtype(fleet[keys[0]]):
        fig = _lines(fleet, keys[0])
    elif len(keys) == 2 and len(fleet) == fleet[keys[0]].nunique() * fleet[keys[1]].nunique():
        fig = _heatmaps(fleet, keys)
    else:
        fig = _points(fleet, keys)
    _write(fig, path)
    return path


def _lines(fleet, key):
    fig, ax = plt.subplots(figsize=(8, 4.8))
    rows = fleet.sort_values(key)
    for col, label in _methods(fleet).items():
        ax.plot(rows[key].to_numpy(dtype=float), rows[col], marker="o", label=label)
    return _finished(fig, ax, key_label(key))


def _finished(fig, ax, xlabel: str):
    """A one-axis sweep figure's labels, title and legend."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(TVV_LABEL)
    ax.set_title("Sweep: the fleet's vented mass by method")
    ax.legend()
    fig.tight_layout()
    return fig


def _points(fleet, keys):
    methods = _methods(fleet)
    fig, ax = plt.subplots(figsize=(max(8.0, 0.35 * len(fleet) + 3), 4.8))
    x = np.arange(len(fleet))
    width = 0.7 / max(1, len(methods))
    for i, (col, label) in enumerate(methods.items()):
        ax.plot(x + (i - (len(methods) - 1) / 2) * width, fleet[col], marker="o",
                linestyle="none", label=label)
    ax.set_xticks(x)
    ax.set_xticklabels([", ".join(str(r[k]) for k in keys) for _, r in fleet.iterrows()],
                       rotation=45 if len(fleet) > 6 else 0, ha="right" if len(fleet) > 6
                       else "center", fontsize=8)
    return _finished(fig, ax, ", ".join(key_label(k) for k in keys))


def _heatmaps(fleet, keys):
    methods = _methods(fleet)
    across, down = (sorted(fleet[k].unique()) for k in keys)
    values = {col: fleet.pivot_table(index=keys[1], columns=keys[0], values=col)
              .reindex(index=down, columns=across).to_numpy(dtype=float) for col in methods}
    low = min(np.nanmin(v) for v in values.values())
    high = max(np.nanmax(v) for v in values.values())
    fig, axes = plt.subplots(1, len(methods), figsize=(3.6 * len(methods) + 1.2, 4.0),
                             squeeze=False, layout="constrained")
    for ax, (col, label) in zip(axes[0], methods.items()):
        image = ax.imshow(values[col], origin="lower", cmap="viridis", vmin=low, vmax=high,
                          aspect="auto")
        for (i, j), v in np.ndenumerate(values[col]):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if v < (low + high) / 2 else "black")
        ax.set_xticks(range(len(across)), [str(v) for v in across])
        ax.set_yticks(range(len(down)), [str(v) for v in down])
        ax.set_xlabel(key_label(keys[0]))
        ax.set_title(label)
    axes[0][0].set_ylabel(key_label(keys[1]))
    fig.colorbar(image, ax=list(axes[0]), label=TVV_LABEL, shrink=0.9)
    fig.suptitle("Sweep: the fleet's vented mass by method")
    return fig


def _state_map(fleet, state, others):
    """One tile map per method (one month) or per month (every vehicle, MOVES' method's
    difference named in each tile)."""
    methods = _methods(fleet)
    month = next((k for k in others if k.endswith("moves_zone__month")), None)
    if month is not None and fleet[month].nunique() > 1:
        panels = [(f"month {m}", rows, "per_vehicle_tvv_g")
                  for m, rows in fleet.groupby(month, sort=True)]
        title = "Every vehicle's TVV per vehicle over the run [g] by state and month"
    else:
        panels = [(label, fleet, col) for col, label in methods.items()]
        title = "The fleet's TVV per vehicle over the run [g] by state, by method"
    low = min(float(rows[col].min()) for _, rows, col in panels)
    high = max(float(rows[col].max()) for _, rows, col in panels)
    cols = len(panels) if len(panels) <= 3 else 4
    n_rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(n_rows, cols, figsize=(4.3 * cols + 1.2, 3.1 * n_rows + 0.8),
                             squeeze=False, layout="constrained")
    cmap = plt.get_cmap("viridis")
    norm = plt.Normalize(low, high if high > low else low + 1.0)
    # MOVES' method against every vehicle, written in the tiles of one panel a month (or of
    # MOVES' method's own panel).
    noted = "per_vehicle_tvv_g" if month is not None and len(panels) > 1 and \
        panels[0][2] == "per_vehicle_tvv_g" and "aggregate_published_tvv_g" in fleet \
        and fleet[month].nunique() > 1 else "aggregate_published_tvv_g"
    for ax, (label, rows, col) in zip(axes.ravel(), panels):
        _tiles(ax, rows.set_index(state), col, cmap, norm,
               col == noted and "aggregate_published_tvv_g" in rows)
        ax.set_title(label, fontsize=10)
    for ax in axes.ravel()[len(panels):]:
        ax.remove()
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=[a for a in axes.ravel()
                                                                  if a.figure is fig],
                 label=TVV_LABEL, shrink=0.8)
    fig.suptitle(title + (" (each tile: MOVES' method vs every vehicle, %)"
                          if "aggregate_published_tvv_g" in fleet else ""), fontsize=10)
    return fig


def _tiles(ax, by_state, col, cmap, norm, with_moves):
    """The tile map on one axis; states the sweep did not run are grey outlines."""
    for code, (row, column) in TILES.items():
        ran = code in by_state.index
        value = float(by_state.loc[code, col]) if ran else np.nan
        face = cmap(norm(value)) if ran and np.isfinite(value) else "#eeeeee"
        ax.add_patch(plt.Rectangle((column, -row), 0.94, 0.94, facecolor=face,
                                   edgecolor="#999999", linewidth=0.5))
        dark = ran and np.isfinite(value) and norm(value) < 0.5
        text = code
        if ran and with_moves:
            per = float(by_state.loc[code, "per_vehicle_tvv_g"])
            moves = float(by_state.loc[code, "aggregate_published_tvv_g"])
            if per > 0:
                text += f"\n{100 * (moves - per) / per:+.0f}"
        ax.text(column + 0.47, -row + 0.47, text, ha="center", va="center", fontsize=6,
                color="white" if dark else "black")
    ax.set_xlim(-0.1, 12.1)
    ax.set_ylim(-7.1, 1.0)
    ax.set_aspect("equal")
    ax.axis("off")
