"""The run's figures by name, the tables each reads, and the worker that draws them, so that a
run asks for each figure as soon as its tables are written without loading matplotlib
(:mod:`fleetsim.plot` draws them, in a worker of :mod:`fleetsim.concurrency`)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

from fleetsim import concurrency

#: The figures (:data:`fleetsim.plot.FIGURES`), in the order a run draws them.
FIGURE_NAMES = ("tvg_tvv_curves", "load_traces", "normalized_curves", "model_years",
                "daily_tvv_by_method")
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
    #: the day(s) model_years.png draws: "last" (a multiday soak's fullest), "all" or a day
    model_year_day: str | int = "last"

    def files(self, path: Path) -> list[Path]:
        """The files a figure named ``path`` (``figures/NAME.png``) is written as."""
        return [Path(path).with_suffix(f".{f}") for f in self.formats]


#: The PNGs' default resolution [dots per inch]; the figures' sizes are in inches.
DEFAULT_DPI = 110
#: The formats ``--figure-format`` takes.
FIGURE_FORMATS = ("png", "pdf", "svg")
DPI_RANGE = (50, 1200)


def bad_model_year_day(choice, last_day: int | None = None):
    """The one line for a ``model_year_day`` that is not ``last``, ``all`` or a day of the run
    (days 1..``last_day``, where the run is known)."""
    from fleetsim.errors import FleetsimInputError

    days = f"1–{last_day}" if last_day is not None else "1, 2, …"
    return FleetsimInputError(f"model_year_day (--model-year-day): last, all or a day of the "
                              f"run ({days}), got {choice!r}")


def check_figure_output(formats=None, dpi=None, model_year_day="last",
                        days: int | None = None) -> FigureOutput:
    """``--figure-format`` (a comma list, or a sequence), ``--dpi`` and ``--model-year-day``
    (``last``, ``all`` or a day's number, at most ``days`` where the run's days are known;
    otherwise checked as the figure is drawn), checked: one line naming the option and what it
    takes."""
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
    day = model_year_day.strip().lower() if isinstance(model_year_day, str) else model_year_day
    if isinstance(day, str) and day.isdigit():
        day = int(day)
    if day not in ("last", "all") and (isinstance(day, bool) or not isinstance(day, int)
                                       or day < 1 or (days is not None and day > days)):
        raise bad_model_year_day(day if type(day) is int else model_year_day, days)
    return FigureOutput(chosen, dpi or 0, day)


class FigureWorker:
    """Draws a run folder's figures in a worker process (:func:`fleetsim.concurrency.
    figure_workers`; here where a fork is not safe): start it early, :meth:`draw` each figure
    once its tables are written, then :meth:`wait`. One worker, and a second for a run of many
    groups (:meth:`widen`), whose figures take longer to draw than the second import of
    matplotlib costs (benchmarks/README.md: on a small run the second import is the larger)."""

    def __init__(self):
        self.pools = [concurrency.figure_workers() if concurrency.may_fork()
                      else concurrency.Inline()]
        self.asked: list = []  # (pool, future, args)

    @property
    def workers(self):
        """Return the first pool (its processes, for the tests that stop one)."""
        return self.pools[0]

    def widen(self) -> None:
        """Add a second worker, forked now (it imports matplotlib while the run goes on)."""
        if len(self.pools) == 1 and isinstance(self.pools[0], concurrency.Workers) \
                and concurrency.may_fork():
            self.pools.append(concurrency.figure_workers())

    def draw(self, run_dir: Path, names=None, output: FigureOutput | None = None) -> None:
        """Ask for ``names`` (default: every figure) of ``run_dir``, whose tables must be
        written, in ``output``'s formats and resolution; returns at once."""
        # One request a figure, the pools in turn: the workers draw them side by side.
        for part in [None] if names is None else [[n] for n in names]:
            pool = self.pools[len(self.asked) % len(self.pools)]
            args = ("fleetsim.plot", "draw_request", str(run_dir), part, output or FigureOutput())
            self.asked.append((pool, pool.submit(concurrency.call, *args), args))

    def wait(self) -> list[Path]:
        """The files drawn for every request (here, what a worker that died left undrawn);
        the warnings are re-issued here, the first error raised."""
        done = {}
        for pool in self.pools:
            mine = {str(i): (future, args) for i, (p, future, args) in enumerate(self.asked)
                    if p is pool}
            futures = {k: f for k, (f, _) in mine.items()}
            if isinstance(pool, concurrency.Workers):
                done.update(pool.results(futures, concurrency.call,
                                         {k: (args, {}) for k, (_, args) in mine.items()}))
            else:
                done.update(pool.results(futures))
            pool.close()
        answers = [done[str(i)] for i in range(len(self.asked))]
        for message in (m for a in answers for m in a["warnings"]):
            warnings.warn(message, stacklevel=2)
        for answer in answers:
            if answer["error"]:
                raise RuntimeError(f"drawing the figures failed: {answer['error']}")
        return [Path(p) for a in answers for p in a["files"]]

    def kill(self) -> None:
        """Stop the workers at once: the run is being abandoned, and they must not write into
        the folder the run is about to remove."""
        for pool in self.pools:
            pool.kill()
