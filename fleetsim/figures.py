"""The run's figures by name: the sets the figure process draws side by side, and the tables
each reads, so that a run asks for each figure as soon as its tables are written without
loading matplotlib (:mod:`fleetsim.plot` draws them, :mod:`fleetsim.plot_process` serves
them)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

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


@dataclass(frozen=True)
class FigureOutput:
    """How figures are written: their formats (PNG, and PDF and SVG for papers) and the PNGs'
    resolution. The default is a PNG at :data:`DEFAULT_DPI` for screens; ``--dpi 300`` gives
    print; PDF and SVG are vector (their text and lines scale; ``dpi`` sizes nothing in them)."""

    formats: tuple[str, ...] = ("png",)
    dpi: int = 0  # 0: DEFAULT_DPI

    def files(self, path: Path) -> list[Path]:
        """The files a figure named ``path`` (``figures/NAME.png``) is written as."""
        return [Path(path).with_suffix(f".{f}") for f in self.formats]


#: The PNGs' default resolution [dots per inch]; the figures' sizes are in inches.
DEFAULT_DPI = 110
#: The formats ``--figure-format`` takes.
FIGURE_FORMATS = ("png", "pdf", "svg")
DPI_RANGE = (50, 1200)


def check_figure_output(formats=None, dpi=None) -> FigureOutput:
    """``--figure-format`` (a comma list, or a sequence) and ``--dpi``, checked: one line naming
    the option and what it takes."""
    from fleetsim.errors import FleetsimInputError  # here: importing this module loads no NumPy

    if formats is None:
        chosen = ("png",)
    elif not isinstance(formats, str | list | tuple):
        raise FleetsimInputError(f"figure_format (--figure-format): a comma list of "
                                 f"{', '.join(FIGURE_FORMATS)}, got {formats!r}")
    else:
        items = formats.split(",") if isinstance(formats, str) else list(formats)
        chosen = tuple(dict.fromkeys(str(f).strip().lower() for f in items))
        bad = [f for f in chosen if f not in FIGURE_FORMATS]
        if bad or not chosen:
            raise FleetsimInputError(f"figure_format (--figure-format): a comma list of "
                                     f"{', '.join(FIGURE_FORMATS)}, got {formats!r}")
    if dpi is not None and (isinstance(dpi, bool) or not isinstance(dpi, int)
                            or not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]):
        raise FleetsimInputError(f"dpi (--dpi): a whole number in [{DPI_RANGE[0]}, "
                                 f"{DPI_RANGE[1]}], got {dpi!r}")
    return FigureOutput(chosen, dpi or 0)
