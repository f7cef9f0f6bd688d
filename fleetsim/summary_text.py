"""The run's summary as text: what ``fleetsim run`` prints at the end and ``fleetsim show``
prints of a run folder, read from the folder's small tables so both say the same.

It fits a screen (about 60 lines at most): the fleet's daily TVV per vehicle by method, the
split of the gap to MOVES' own method, the model years furthest from every vehicle, the fits
where there are few, and where the files are. Everything else is in the Parquet files and
``fleetsim show RUN --groups | --fits``. Methods keep their one name everywhere (columns,
figures, docs): ``per-vehicle``, ``aggregate``, ``aggregate-fit``, ``aggregate-published``, and
with ``-fleetsim`` the same under fleetsim's own convention in a run of MOVES' convention.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pandas as pd

from fleetsim.config import WHOLE_FLEET
from fleetsim.errors import FleetsimInputError

#: Values below this print as 0.00, so a percentage of them says nothing.
DISPLAY_PRECISION_G = 0.005
#: Groups (or fit rows) printed one by one at most; beyond, the fleet rows and the worst few.
MANY = 12
WORST = 5
METHODS = {"per_vehicle_tvv_g": "per-vehicle", "aggregate_tvv_g": "aggregate",
           "aggregate_fit_tvv_g": "aggregate-fit",
           "aggregate_published_tvv_g": "aggregate-published"}
METHODS_REVERSE = {v: k for k, v in METHODS.items()}


def count(n: int, noun: str) -> str:
    """``1 group``, ``2 groups``, ``1,000 vehicles``."""
    return f"{n:,} {noun}{'s' * (n != 1)}"


#: The summary's width: every line fits a terminal of this many columns. A table wider than
#: this is wrapped: its label columns (group, day …) repeated, its other columns in turn.
WIDTH = 100
#: Columns that label a row: repeated in each part of a wrapped table.
LABELS = ("group", "day", "kind", "curve", "model year", "point")


def fmt_table(df: pd.DataFrame, floats: str = "{:,.2f}", width: int = WIDTH) -> str:
    """A table as text, right-aligned numbers, at most ``width`` columns: a wider one is
    wrapped into parts that each repeat the row labels (:data:`LABELS`)."""
    cols = list(df.columns)
    cells = [[str(c) for c in cols]]
    for _, r in df.iterrows():
        cells.append([floats.format(v) if isinstance(v, float) else str(v) for v in r])
    widths = [max(len(row[i]) for row in cells) for i in range(len(cols))]
    labels = [i for i, c in enumerate(cols) if c in LABELS and i == cols.index(c)]
    labels = labels[:next((k for k, i in enumerate(labels) if i != k), len(labels))]
    parts, part = [], []
    used = sum(widths[i] + 2 for i in labels)
    for i in range(len(labels), len(cols)):
        if part and used + widths[i] > width:
            parts.append(part)
            part, used = [], sum(widths[j] + 2 for j in labels)
        part.append(i)
        used += widths[i] + 2
    parts.append(part)
    out = []
    for part in parts:
        shown = labels + part
        lines = ["  ".join(row[i].ljust(widths[i]) if i == 0 else row[i].rjust(widths[i])
                           for i in shown) for row in cells]
        lines.insert(1, "  ".join("-" * widths[i] for i in shown))
        out.append("\n".join(lines))
    return "\n\n".join(out)


def title(text: str, width: int = WIDTH) -> str:
    """A line of prose, wrapped to ``width`` columns (paths and words never broken)."""
    return textwrap.fill(text, width, break_long_words=False, break_on_hyphens=False)


def percent(diff, base) -> list:
    return ["–" if abs(b) < DISPLAY_PRECISION_G else f"{100 * d / b:,.2f}"
            for d, b in zip(diff, base)]


def fleet_row_names(present: set[str], groups: list[tuple[str, str | None]]) -> list[str]:
    """The comparison rows that stand for a run's whole fleet, given the rows ``present`` and
    each group's (name, MOVES fleet it came from or None): the one MOVES fleet every group
    came from; else ``(all)``, where the run has it (several groups); else the MOVES fleets;
    else the one group. The summary's fleet rows and a sweep's row per point."""
    parents = list(dict.fromkeys(parent for _, parent in groups if parent))
    if len(parents) == 1 and all(parent == parents[0] for _, parent in groups):
        return parents
    if WHOLE_FLEET in present:
        return [WHOLE_FLEET]
    return parents or [groups[0][0]]


class RunFolder:
    """A run folder's small tables, read once."""

    def __init__(self, path):
        # Shown as given; read through its absolute form: pandas would read "~" as the home
        # folder, and the path is taken as written.
        self.path = Path(path)
        self.folder = self.path.absolute()
        self.manifest = self._read("manifest.json", lambda p: json.loads(
            p.read_text(encoding="utf-8")))
        self.comparison = self._read("comparison.parquet", pd.read_parquet)
        self.fits = self._read("fits.parquet", pd.read_parquet)
        self.hourly = self._read("fleet_hourly.parquet", pd.read_parquet)
        try:
            self.groups = self.manifest["scenario"]["groups"]
            self.parents = list(dict.fromkeys(g["parent"] for g in self.groups
                                              if g.get("parent")))
        except (KeyError, TypeError, AttributeError):
            raise FleetsimInputError(f"RUN_DIR: {path}: manifest.json has no scenario groups; "
                                     "is it a fleetsim run folder? (rerun the scenario to "
                                     "rewrite it)") from None

    def _read(self, name: str, reader):
        """A file of the folder, or one line naming it and why it cannot be read."""
        path = self.folder / name
        if path.exists() and not path.is_file():  # a named pipe would hang the reader
            raise FleetsimInputError(f"RUN_DIR: {path}: not a plain file; rerun the scenario "
                                     "to rewrite the folder")
        try:
            return reader(path)
        except Exception as exc:  # noqa: BLE001 - a truncated or foreign file is the user's input
            first = (str(exc).splitlines() or [type(exc).__name__])[0]
            raise FleetsimInputError(f"RUN_DIR: {self.path / name}: cannot read it "
                                     f"({first}); rerun the scenario to rewrite the folder"
                                     ) from None

    @property
    def moves(self) -> bool:
        return self.manifest.get("aggregate_convention") == "moves"

    def fleet_rows(self) -> list[str]:
        """The rows that stand for the whole fleet (:func:`fleet_row_names`)."""
        return fleet_row_names(set(self.comparison.group),
                               [(g["name"], g.get("parent")) for g in self.groups])

    def group_totals(self) -> pd.DataFrame:
        """Per group over the whole run: vehicles, TVG and TVV per vehicle, vented share, and
        each aggregate method's TVV."""
        pv = self.hourly[self.hourly.method == "per-vehicle"]
        sums = pv.groupby("group", sort=False)[["tvg_g", "tvv_g"]].sum()
        run = self.comparison.groupby("group", sort=False)[
            [c for c in METHODS if c != "per_vehicle_tvv_g"]].sum(min_count=1)
        rows = []
        counts = self.manifest.get("group_vehicles", {})
        for g in self.groups:
            tvg, tvv = sums.loc[g["name"]]
            rows.append({"group": g["name"], "vehicles": int(counts.get(g["name"],
                                                                         g["vehicles"])),
                         "TVG g/veh": float(tvg), "TVV g/veh": float(tvv),
                         "vented %": 100 * float(tvv) / float(tvg) if tvg > 0 else float("nan"),
                         **{METHODS[c]: float(run.loc[g["name"], c]) for c in run.columns
                            if run[c].notna().any()}})
        return pd.DataFrame(rows)


def daily_table(comparison: pd.DataFrame, groups: list[str]) -> pd.DataFrame:
    c = comparison[comparison.group.isin(groups)]
    out = c[["group", "day"]].copy()
    for col, name in METHODS.items():
        if c[col].notna().any():
            out[name] = c[col]
    for name in ("aggregate", "aggregate-published"):
        if name in out:
            out[f"{name} vs per-vehicle %"] = percent(
                c[METHODS_REVERSE[name]] - c["per_vehicle_tvv_g"], c["per_vehicle_tvv_g"])
    if c["drove_share"].notna().any():
        out["drove %"] = (c["drove_share"] * 100).map("{:.1f}".format)
    if c["per_vehicle_tvv_p05_g"].notna().any():
        out["per-vehicle 5–95 %"] = [f"{a:.2f}–{b:.2f}" for a, b in zip(
            c["per_vehicle_tvv_p05_g"], c["per_vehicle_tvv_p95_g"])]
    return out


def gap_split(comparison: pd.DataFrame, groups: list[str]) -> pd.DataFrame:
    """Over the run, per vehicle: every vehicle, the aggregate under fleetsim's convention and
    under MOVES', and what each step adds, in order: leakers' canisters (fleetsim's leakers
    load (1 − k)·TVG into them, MOVES' do not), averaging the vehicles, MOVES' algorithm (TVG
    window, overnight cap, tail), MOVES' soak weights, MOVES' scaling of the average vehicle by
    gasoline's share. Each MOVES step is computed on its own (comparison's columns); averaging
    is what is left between every vehicle and the aggregate."""
    steps = {"moves_algorithm_tvv_g": "MOVES' algorithm", "moves_weights_tvv_g": "MOVES' weights",
             "moves_scaling_tvv_g": "MOVES' scaling"}
    by = comparison[comparison.group.isin(groups)].groupby("group", sort=False)[
        ["per_vehicle_tvv_g", "aggregate_fleetsim_tvv_g", "aggregate_tvv_g",
         "leak_canister_tvv_g", *steps]].sum()
    split = by.reset_index().rename(columns={
        "per_vehicle_tvv_g": "per-vehicle", "aggregate_fleetsim_tvv_g": "aggregate-fleetsim",
        "aggregate_tvv_g": "aggregate", **steps})
    split["leakers' canisters"] = 0.0 - split.pop("leak_canister_tvv_g")  # 0, not -0
    split["averaging"] = (split["aggregate-fleetsim"] - split["per-vehicle"]
                          - split["leakers' canisters"])
    return split[["group", "per-vehicle", "leakers' canisters", "averaging", "aggregate-fleetsim",
                  *steps.values(), "aggregate"]]


def worst_model_years(folder: RunFolder) -> pd.DataFrame:
    """The model years whose MOVES method (aggregate-published: MOVES' curves) is furthest
    from every vehicle, per vehicle per day over the run."""
    c = folder.comparison
    members = [g["name"] for g in folder.groups if g.get("parent")]
    mean = c[c.group.isin(members)].groupby("group", sort=False)[
        ["per_vehicle_tvv_g", "aggregate_published_tvv_g", "aggregate_fit_tvv_g"]].mean()
    mean = mean.reset_index().rename(columns={
        "group": "model year", **{k: v for k, v in METHODS.items()}})
    diff = mean["aggregate-published"] - mean["per-vehicle"]
    mean["aggregate-published vs per-vehicle %"] = percent(diff, mean["per-vehicle"])
    # Furthest by the number shown: the percentage (a model year below the display's
    # precision has none, and comes last).
    share = (diff / mean["per-vehicle"]).where(mean["per-vehicle"].abs()
                                               >= DISPLAY_PRECISION_G)
    order = share.abs().sort_values(ascending=False, na_position="last").index[:WORST]
    return mean.loc[order]


def moves_inputs_lines(manifest: dict) -> list[str]:
    """Where each MOVES input came from (a run with ``[moves] database``), table by table."""
    inputs = manifest.get("moves_inputs") or {}
    if not inputs:
        return []
    by_source: dict[str, list[str]] = {}
    for table, source in inputs.items():
        by_source.setdefault(source, []).append(table)
    text = "; ".join(f"{', '.join(tables)} from {source}" for source, tables in by_source.items())
    return [*textwrap.wrap(f"MOVES inputs: {text}.", 100), ""]


def summary_text(path, seconds: float | None = None) -> str:
    """The summary of the run folder at ``path`` (module docstring)."""
    f = RunFolder(path)
    m = f.manifest
    convention = " (MOVES5's convention)" if f.moves else ""
    seconds = m["seconds"]["total"] if seconds is None else seconds
    n_vehicles = int(m.get("vehicles", sum(int(g["vehicles"]) for g in f.groups)))
    lines = [f"fleetsim run {m['scenario_name']}: {count(n_vehicles, 'vehicle')} in "
             f"{count(len(f.groups), 'group')}, {m['park_hours']} park hours, engine "
             f"{m['engine']}, {seconds:.1f} s", ""]
    lines += moves_inputs_lines(m)
    user_groups = [g["name"] for g in f.groups]
    if len(user_groups) <= MANY:
        lines += ["Per group (weighted mean per vehicle over the whole run) [g]:",
                  fmt_table(f.group_totals()), ""]
    fleet = f.fleet_rows()
    shown = fleet if len(user_groups) > MANY or f.parents else [*user_groups, *fleet]
    shown = list(dict.fromkeys(shown))
    lines += [f"Daily TVV per vehicle [g]: every vehicle simulated vs the aggregate "
              f"method{convention}:", fmt_table(daily_table(f.comparison, shown)), ""]
    if f.moves:
        lines += ["Where the gap between MOVES and every vehicle comes from [g/veh over the "
                  "run], step by step: leakers' canisters (fleetsim's load (1 − k)·TVG, "
                  "MOVES' do not), averaging the vehicles, MOVES' algorithm (TVG window, "
                  "overnight cap, tail), MOVES' soak weights (its double count, cold-soak "
                  "minutes, five-day cap), MOVES' scaling by gasoline's share:",
                  fmt_table(gap_split(f.comparison, fleet)), ""]
    if f.parents:
        lines += [f"The {WORST} model years furthest from every vehicle (TVV per vehicle per "
                  "day [g]; all of them: fleetsim show RUN --groups):",
                  fmt_table(worst_model_years(f)), ""]
    if (f.folder / "totals.parquet").is_file():
        totals = pd.read_parquet(f.folder / "totals.parquet")
        rows = totals[totals.group.isin(fleet)]
        if len(rows):
            table = rows[["group", "day", "population", *[c for c in rows.columns
                                                         if c.endswith("_kg")
                                                         and rows[c].notna().any()]]]
            lines += ["Inventory of the real fleet [kg/day] (population × TVV per vehicle; "
                      "every group: totals.parquet):",
                      fmt_table(table.rename(columns=lambda c: c.replace("_tvv_kg", "")
                                             .replace("_", "-"))), ""]
    if (f.folder / "inventory_monthly.parquet").is_file():
        lines += _monthly_lines(pd.read_parquet(f.folder / "inventory_monthly.parquet"), fleet)
    if (f.folder / "moves_output.parquet").is_file():
        lines += _moves_output_lines(pd.read_parquet(f.folder / "moves_output.parquet"))
    fits = fits_table(f)
    if 0 < len(fits) <= MANY:
        points = m["scenario"]["analysis"]["fit_curve"]
        lines += [f"Rotated-hyperbola fits to each group's {points} curve, beside the published "
                  "set on the same points [g] (daily: worst daily TVV error along the "
                  "aggregate's path):", fmt_table(fits, floats="{:.4g}"), ""]
    lines += [f"Wrote {f.path} (fleetsim show {f.path} --groups | --fits for the tables not "
              "shown)"]
    return "\n".join(title(line) if "\n" not in line else line for line in lines)


def _monthly_lines(monthly: pd.DataFrame, fleet: list) -> list[str]:
    """The fleet's inventory per month, each method's over every fuel type [kg/month]."""
    rows = monthly[monthly.group.isin(fleet)]
    if not len(rows):
        return []
    month, days = int(rows.month.iloc[0]), float(rows.days.iloc[0])
    when = (f"{MONTH_NAMES[month]}, {days:g} days" if month > 0
            else f"a mean month of {days:.2f} days: the run names no month")
    table = (rows.groupby(["group", "method"], sort=False).tvv_kg.sum().unstack("method")
             .reindex(columns=[m for m in METHODS.values() if m in set(rows.method)])
             .reset_index())
    return [f"Inventory per month [kg/month] ({when}; the run's mean day × its days; by model "
            "year and fuel type: inventory_monthly.parquet):", fmt_table(table), ""]


def _moves_output_lines(rows: pd.DataFrame) -> list[str]:
    """MOVES' movesOutput rows summed per method and dayID [kg per week's days of the type]."""
    days = {5: "weekdays (5)", 2: "weekend (2)"}
    table = (rows.groupby(["method", "dayID"], sort=False).emissionQuant.sum().div(1000.0)
             .unstack("dayID").rename(columns=lambda d: days.get(int(d), str(d)))
             .reindex([m for m in METHODS.values() if m in set(rows.method)]).reset_index())
    return ["MOVES' movesOutput rows [kg over a week's days of each dayID] (MOVES' TVV-8/9 for "
            "its method, every vehicle's own grams beside it; by hourID, model year, regClass "
            "and fuel type: moves_output.parquet, fleetsim export --output-database):",
            fmt_table(table), ""]


#: Month names of MOVES' monthID 1..12.
MONTH_NAMES = dict(enumerate(("January", "February", "March", "April", "May", "June", "July",
                              "August", "September", "October", "November", "December"), 1))


def fits_table(f: RunFolder) -> pd.DataFrame:
    points = f.manifest["scenario"]["analysis"]["fit_curve"]
    fits = f.fits[(f.fits.points == points) & (f.fits.kind != "export")]
    return fits[["group", "kind", "curve_name", "A", "B", "C", "D", "E", "F", "slope", "rmse_g",
                 "rmse_below_200g", "max_abs_err_g", "max_daily_err_g"]].rename(columns={
                     "curve_name": "curve", "rmse_g": "rmse", "rmse_below_200g": "rmse<200g",
                     "max_abs_err_g": "max err", "max_daily_err_g": "daily"})


def show_text(path, what: str) -> str:
    """``fleetsim show RUN --groups`` (every group's run totals and daily rows) or ``--fits``
    (every fit)."""
    f = RunFolder(path)
    if what == "fits":
        return fmt_table(fits_table(f), floats="{:.4g}")
    groups = list(dict.fromkeys([g["name"] for g in f.groups] + f.fleet_rows()))
    return "\n".join([fmt_table(f.group_totals()), "",
                      fmt_table(daily_table(f.comparison, groups))])
