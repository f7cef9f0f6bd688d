"""The run's figures by name: the sets the figure process draws side by side, and the tables
each reads, so that a run asks for each figure as soon as its tables are written without
loading matplotlib (:mod:`fleetsim.plot` draws them, :mod:`fleetsim.plot_process` serves
them)."""

from __future__ import annotations

#: The figures (:data:`fleetsim.plot.FIGURES`) in sets: a request's figures of each set are
#: drawn by a forked copy of the figure process of their own
#: (:class:`fleetsim.plot_process._Drawing`), so both cores draw. A run asks for
#: the load traces first (:func:`figures_of`), then for the rest, in three sets of about a
#: third of their time each (a MOVES fleet's: the curves' figure alone is the largest), so
#: that the two cores finish together rather than one waiting for the longer of two halves
#: (benchmarks/README.md).
SPLIT = (("tvg_tvv_curves", "load_traces"), ("normalized_curves", "model_years"),
         ("daily_tvv_by_method",))
FIGURE_NAMES = tuple(n for names in SPLIT for n in names)
#: The tables each figure reads: the load traces' are written before the analysis finishes,
#: the curves' figures' once the groups' tables are, while the fleet's are made.
FIGURE_TABLES = {
    "tvg_tvv_curves": ("curves", "fits", "average_vehicles"),
    "normalized_curves": ("curves", "traces", "average_vehicles"),
    "daily_tvv_by_method": ("fleet_hourly", "comparison"),
    "load_traces": ("traces",),
    "model_years": ("comparison",),
}


def figures_of(written, asked=()) -> list[str]:
    """The figures not in ``asked`` whose tables are all in ``written``."""
    return [n for n in FIGURE_NAMES
            if n not in asked and all(t in written for t in FIGURE_TABLES[n])]
