"""The command line: thin, it parses, calls the library and prints a short summary.

Bad input of any kind is one line on stderr naming the key, exit status 2, no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import signal
import sys
import warnings
from pathlib import Path

from fleetsim import process
from fleetsim.config import ENGINES
from fleetsim.interrupts import Interrupted
from fleetsim.threads import one_thread_by_default

DESCRIPTION = """\
Simulate evaporative emissions of parked vehicle fleets, every vehicle its own agent (its tank,
carbon canister and real-world capacity), and compare them with EPA's aggregate DELTA/MOVES
method on the same fleet: TVG-TVV curves, rotated-hyperbola fits and a MOVES cumTVVCoeffs
export. Units: °F, psi, inHg, gallons, grams, minutes."""
EPILOG = """\
examples:
  fleetsim run scenarios/e77-nonideal.toml          # writes outputs/e77-nonideal/
  fleetsim validate my-fleet.toml                   # check a scenario without running it
  fleetsim plot outputs/e77-nonideal                # redraw a run's figures
Exit status: 0 done, 2 bad input (one line on stderr names the key), 1 an internal error,
128 + N interrupted by signal N. Docs: README.md, scenarios/README.md, docs/."""

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1


def _on_signal(signum, frame):
    """The first SIGINT or SIGTERM: from now on both are ignored (the command is ending, and
    its cleanup must not be cut short by a second one), and the command unwinds."""
    _ignore_signals()
    raise Interrupted(signum)


def _ignore_signals() -> None:
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(s, signal.SIG_IGN)
        except ValueError:  # not the main thread
            return


class OneLineParser(argparse.ArgumentParser):
    """argparse, with a usage error as one line naming the option and where help is."""

    def error(self, message: str):
        print(f"fleetsim: error: {message} (see `{self.prog} --help`)", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


class _OneLineWarnings:
    """``warnings.showwarning`` for the command line: one line per distinct message, once."""

    def __init__(self):
        self.seen: set[str] = set()

    def __call__(self, message, category, filename, lineno, file=None, line=None):
        from fleetsim.errors import FleetsimWarning

        if not issubclass(category, FleetsimWarning) and not os.environ.get("FLEETSIM_DEBUG"):
            return  # a library's own warning (NumPy's overflow) is not the user's to read
        text = str(message).splitlines()[0] if str(message) else category.__name__
        if text not in self.seen:
            self.seen.add(text)
            print(f"fleetsim: warning: {text}", file=sys.stderr)


def _count(n: int, noun: str) -> str:
    from fleetsim.summary_text import count

    return count(n, noun)


#: Set by :func:`console`: the command owns its process and its garbage collector.
_OWNS_PROCESS = False


def cmd_run(args) -> int:
    # The figure process first, where the command owns its process: it imports matplotlib on
    # the other core while this one imports the rest. Killed here if the run never takes it
    # over.
    plotter = None
    if _OWNS_PROCESS and not args.no_figures:
        from fleetsim.figures import FigureWorker  # loads no NumPy: it forks the worker

        plotter = FigureWorker()
    try:
        with process.imports_without_collector(_OWNS_PROCESS):
            from fleetsim.analysis import report  # noqa: F401 - the run's heavy imports
            from fleetsim.fleet import load_compiled
            from fleetsim.runner import check_run_options, default_out_dir, run
            from fleetsim.scenario import load_scenario

            load_compiled()  # Numba's one-time setup, here with the imports

        if _is_sweep_file(args.scenario):
            raise _wrong_file(args.scenario, "a sweep file (it has [sweep])", "sweep")
        scenario = load_scenario(args.scenario)
        check_run_options(scenario, args.engine, args.chunk_size, args.workers, args.scheduler)
        out = Path(args.out) if args.out is not None else default_out_dir(scenario)
        result = run(scenario, out, force=args.force, engine=args.engine,
                     hourly_vehicles=True if args.hourly_vehicles else None,
                     chunk_size=args.chunk_size, figures=not args.no_figures,
                     workers=args.workers, scheduler=args.scheduler, plotter=plotter,
                     figure_formats=args.figure_format, dpi=args.dpi,
                     model_year_day=args.model_year_day)
    except BaseException:
        if plotter is not None:
            plotter.kill()
        raise
    from fleetsim.summary_text import summary_text

    print(summary_text(result.path))
    return 0


def cmd_validate(args) -> int:
    from fleetsim.runner import preflight
    from fleetsim.scenario import load_scenario

    if _is_sweep_file(args.scenario):
        from fleetsim.sweep import point_scenarios

        name, points = point_scenarios(args.scenario)
        for scenario, _ in points:
            preflight(scenario, sample=True)
        print(f"{args.scenario}: ok — a sweep file: sweep {name!r}, "
              f"{_count(len(points), 'point')}, each a valid scenario "
              "(run it with `fleetsim sweep`)")
        return 0
    scenario = load_scenario(args.scenario)
    plan, timeline = preflight(scenario, sample=True)  # tables, every draw, the timeline
    n = len(scenario.groups)
    env = scenario.environment
    where = f" ({env.moves_zone})" if env.moves_zone else ""
    print(f"{args.scenario}: ok — scenario {scenario.name!r}, {_count(n, 'group')}, "
          f"{_count(plan.n_vehicles, 'vehicle')}, {scenario.total_hours} clock hours; "
          f"tank temperature {timeline.tank_f.min():.1f}–{timeline.tank_f.max():.1f} °F, "
          f"ambient profile {min(env.ambient_f):.1f}–{max(env.ambient_f):.1f} °F{where}")
    if scenario.moves_inputs:
        from fleetsim.summary_text import moves_inputs_lines

        print("\n".join(moves_inputs_lines({"moves_inputs": dict(scenario.moves_inputs)})
                        ).rstrip())
    return 0


def _wrong_file(path, what: str, command: str):
    from fleetsim.errors import FleetsimInputError, one_line

    return FleetsimInputError(f"{one_line(path)} is {what}; run it with `fleetsim {command} "
                              f"{one_line(path)}`")


def _is_sweep_file(path) -> bool:
    import tomllib

    from fleetsim.errors import input_file

    path = input_file("scenario", path)  # a file: a named pipe is refused, never read
    try:
        return "sweep" in tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # load_scenario reports it


def cmd_plot(args) -> int:
    from fleetsim.figures import check_figure_output
    from fleetsim.plot import replot

    output = check_figure_output(args.figure_format, args.dpi, args.model_year_day)
    for path in replot(args.run_dir, output):
        print(path)
    return 0


def cmd_export(args) -> int:
    from fleetsim.errors import FleetsimInputError
    from fleetsim.io.moves_db_export import Options, export_database, export_output

    if args.database is None and args.output_database is None:
        raise FleetsimInputError("export: give --database URL (cumTVVCoeffs and/or MOVESOutput, "
                                 "whichever it has) or --output-database URL (MOVESOutput)")
    options = Options(force=args.force, method=args.method, run_id=args.moves_run_id)
    if args.database is not None:
        for line in export_database(args.run_dir, args.database, options):
            print(line)
    if args.output_database is not None:
        print(export_output(args.run_dir, args.output_database, options))
    return 0


def cmd_show(args) -> int:
    from fleetsim.errors import FleetsimInputError
    from fleetsim.summary_text import show_text, summary_text

    if not (Path(args.run_dir) / "manifest.json").is_file():
        raise FleetsimInputError(f"RUN_DIR: {args.run_dir} is not a fleetsim run folder (no "
                                 "manifest.json)")
    if (Path(args.run_dir) / "summary.parquet").is_file() and not (
            Path(args.run_dir) / "comparison.parquet").exists():
        raise FleetsimInputError(f"RUN_DIR: {args.run_dir} is a sweep folder: its table is "
                                 "summary.parquet (what `fleetsim sweep` printed), each point's "
                                 f"run `fleetsim show {args.run_dir}/runs/point-000`")
    what = "fits" if args.fits else "groups" if args.groups else None
    print(show_text(args.run_dir, what) if what else summary_text(args.run_dir))
    return 0


def cmd_reconstruct(args) -> int:
    from fleetsim.reconstruct import reconstruct_file

    result = reconstruct_file(args.record, out=args.out, force=args.force,
                              rvp_psi=args.rvp_psi, ethanol_pct=args.ethanol_pct,
                              pressure_inhg=args.pressure_inhg, headspace_gal=args.headspace_gal,
                              canister_g=args.canister_g)
    print(result.describe())
    return 0


def cmd_sweep(args) -> int:
    from fleetsim.sweep import run_sweep_file

    result = run_sweep_file(args.sweep, out=args.out, force=args.force, engine=args.engine,
                            workers=args.workers, scheduler=args.scheduler,
                            figures=not args.no_figures, figure_formats=args.figure_format,
                            dpi=args.dpi, model_year_day=args.model_year_day)
    print(result.describe())
    return 0


#: The figures' options of run, sweep and plot.
FIGURE_OPTIONS = (
    ("--figure-format", {"metavar": "FORMATS", "help": "the figures' formats, a comma list of "
                         "png, pdf, svg (default png; pdf and svg are vector, for papers)"}),
    ("--dpi", {"type": int, "metavar": "N", "help": "the PNGs' resolution in dots per inch "
               "(default 110; 300 for print)"}),
    ("--model-year-day", {"default": "last", "metavar": "DAY",
                          "help": "the day model_years.png shows: last (default: a multiday "
                                  "soak's fullest), all (a panel a day, one scale) or a day's "
                                  "number (1 = the first)"}),
)


def _engine_options(sp):
    """--engine, --workers, --scheduler."""
    sp.add_argument("--engine", choices=ENGINES,
                    help="override the scenario's engine: vectorized (fast, default), "
                         "agents (one SimPy process per vehicle) or dask (a cluster)")
    sp.add_argument("--workers", type=int, metavar="N",
                    help="with --engine dask: workers of the local cluster (default 2)")
    sp.add_argument("--scheduler", metavar="ADDRESS",
                    help="with --engine dask: address of an existing scheduler, e.g. "
                         "tcp://host:8786")


def _figure_options(sp):
    """--figure-format, --dpi and --model-year-day."""
    for flag, options in FIGURE_OPTIONS:
        sp.add_argument(flag, **options)


def _out_options(sp, default: str):
    """--out and --force."""
    sp.add_argument("--out", metavar="DIR", help=f"output folder (default {default}); "
                    "it must not exist, unless --force")
    sp.add_argument("--force", action="store_true",
                    help="replace the output folder if it is a fleetsim run folder (never "
                         "any other folder)")


def _add_reconstruct(sub):
    """The reconstruct command's parser."""
    rc = sub.add_parser("reconstruct", help="SHED record -> TVG–TVV points and breakthrough",
                        description="Turn a SHED test record into TVG–TVV points, its 2 % "
                                    "breakthrough point and capacity fraction (report V.b–c).")
    rc.add_argument("record", help="CSV with columns time_h [h], temp_f [°F], breakthrough_g "
                                   "[g, cumulative]")
    rc.add_argument("--rvp-psi", type=float, required=True, metavar="PSI",
                    help="Reid vapor pressure of the test fuel [psi]")
    rc.add_argument("--ethanol-pct", type=float, default=0.0, metavar="PCT",
                    help="ethanol content of the fuel [%% by volume] (default 0)")
    rc.add_argument("--pressure-inhg", type=float, default=29.069, metavar="INHG",
                    help="barometric pressure [inHg] (default 29.069, MOVES' low altitude)")
    rc.add_argument("--headspace-gal", type=float, required=True, metavar="GAL",
                    help="tank headspace = tank size × (1 − fill) [gal]")
    rc.add_argument("--canister-g", type=float, required=True, metavar="G",
                    help="rated canister capacity [g]")
    _out_options(rc, "<record name>-tvg-tvv in the current folder")
    rc.set_defaults(func=cmd_reconstruct)


def _add_export(sub):
    """The export command's parser."""
    ex = sub.add_parser("export", help="write a run's rows into MOVES databases",
                        description="Write a run's cumtvvcoeffs_moves.csv rows into the "
                                    "cumTVVCoeffs table of a MOVES input database, and one "
                                    "method's moves_output.parquet rows into the MOVESOutput "
                                    "table of a MOVES output database, on a MariaDB/MySQL "
                                    "server (needs fleetsim[moves-db]): --database writes into "
                                    "whichever of the two tables the database has. Nothing is "
                                    "created; rows already there are replaced only with "
                                    "--force.")
    ex.add_argument("run_dir", help="a run folder of a run with moves_fleet groups")
    ex.add_argument("--database", metavar="URL",
                    help="a MOVES database, e.g. mariadb+pymysql://user@host:3306/movesinput "
                         "(the password from FLEETSIM_MOVES_DB_PASSWORD): its cumTVVCoeffs "
                         "and/or MOVESOutput take the run's rows")
    ex.add_argument("--output-database", metavar="URL",
                    help="a MOVES output database whose MOVESOutput alone takes the rows")
    ex.add_argument("--method", default="per-vehicle",
                    help="the method whose moves_output rows go into MOVESOutput (default "
                         "per-vehicle: every vehicle simulated; aggregate-published: MOVES' "
                         "method)")
    ex.add_argument("--moves-run-id", type=int, default=1, metavar="N",
                    help="the MOVESRunID of the rows in MOVESOutput (default 1)")
    ex.add_argument("--force", action="store_true",
                    help="replace the rows whose key the table holds already")
    ex.set_defaults(func=cmd_export)


def build_parser() -> argparse.ArgumentParser:
    from fleetsim.version import __version__

    p = OneLineParser(prog="fleetsim", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"fleetsim {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="run a scenario and write its output folder",
                       description="Run a scenario file and write its run folder: Parquet "
                                   "tables, figures, manifest and MOVES export.")
    r.add_argument("scenario", help="scenario file (TOML; scenarios/README.md)")
    _out_options(r, "outputs/<scenario name>")
    _engine_options(r)
    r.add_argument("--hourly-vehicles", action="store_true",
                   help="also write vehicle_hourly.parquet, one row per vehicle and hour "
                        "(large: 9 columns × vehicles × hours)")
    r.add_argument("--chunk-size", type=int, metavar="N",
                   help="vehicles simulated at a time (memory; results do not depend on it; "
                        "default 250,000, or 81,920 with [activity])")
    r.add_argument("--no-figures", action="store_true", help="skip the figures")
    _figure_options(r)
    r.set_defaults(func=cmd_run)

    v = sub.add_parser("validate", help="check a scenario (or sweep) file without running it")
    v.add_argument("scenario", help="scenario or sweep file (TOML)")
    v.set_defaults(func=cmd_validate)

    pl = sub.add_parser("plot", help="(re)draw the figures of a run folder")
    pl.add_argument("run_dir", help="a run folder written by fleetsim run")
    _figure_options(pl)
    pl.set_defaults(func=cmd_plot)

    sh = sub.add_parser("show", help="print a run folder's summary, or its tables",
                        description="Print a run folder's summary (what `fleetsim run` "
                                    "printed), every group's rows (--groups) or every fit "
                                    "(--fits).")
    sh.add_argument("run_dir", help="a run folder written by fleetsim run")
    which = sh.add_mutually_exclusive_group()
    which.add_argument("--groups", action="store_true",
                       help="every group's totals over the run and its daily rows")
    which.add_argument("--fits", action="store_true", help="every fit of the run")
    sh.set_defaults(func=cmd_show)

    _add_reconstruct(sub)

    _add_export(sub)

    sw = sub.add_parser("sweep", help="run a base scenario over a grid of overrides",
                        description="Run a sweep file: one run per point of a grid or list of "
                                    "overrides of a base scenario.")
    sw.add_argument("sweep", help="sweep file (TOML; scenarios/README.md)")
    _out_options(sw, "outputs/<sweep name>")
    _engine_options(sw)
    sw.add_argument("--no-figures", action="store_true",
                    help="skip the figures (each point's and the sweep's own)")
    _figure_options(sw)
    sw.set_defaults(func=cmd_sweep)
    return p


#: What each command writes, for the line an interrupt prints: (what, where it stands).
_WRITES = {"run": "--out", "sweep": "--out", "reconstruct": "--out", "plot": "RUN_DIR"}


def _interrupted_line(exc: KeyboardInterrupt, command: str | None) -> str:
    """The last line after a signal: what it was, and what is on disk now."""
    from fleetsim.errors import one_line
    from fleetsim.interrupts import Committed

    what = "terminated (SIGTERM)" if getattr(exc, "signum", None) == signal.SIGTERM else \
        "interrupted"
    left = getattr(exc, "fleetsim_left", None)
    if isinstance(exc, Committed):
        return f"fleetsim: {what} once {one_line(exc.path)} was complete: it is in place"
    if left:
        return f"fleetsim: {what}; the partial output {one_line(left)} could not be removed"
    if command == "plot":
        return f"fleetsim: {what}; the run folder is as it was (nothing was written)"
    if command == "export":  # one transaction: rolled back
        return f"fleetsim: {what}; the database is as it was (nothing was committed)"
    if command in _WRITES:
        done = ("the partial output was removed" if getattr(exc, "fleetsim_removed", False)
                else "nothing was written")
        return f"fleetsim: {what}; {done} and any earlier folder at {_WRITES[command]} is " \
               "untouched"
    return f"fleetsim: {what}"


def main(argv=None) -> int:
    """The command line, with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    previous = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[s] = signal.signal(s, _on_signal)
        except ValueError:  # not the main thread (main() called from a thread): leave it alone
            break
    status = None
    try:
        status = _main(argv)
        return status
    finally:
        # After an interrupt (status 128 + N) the command is ending: its signals stay ignored
        # (a late second SIGTERM must not kill it between its last line and its exit status).
        if not (_OWNS_PROCESS and (status is None or status > 128)):
            for s, handler in previous.items():
                signal.signal(s, handler)


def _main(argv) -> int:
    command = None
    try:
        # Here, not at the top: importing this module loads no NumPy (see console()).
        from fleetsim.errors import FleetsimInputError, FleetsimWarning, one_line

        parser = build_parser()
        args = parser.parse_args(argv)
        command = args.command
        for option in ("chunk_size", "workers"):
            if getattr(args, option, None) is not None and getattr(args, option) < 1:
                print(f"fleetsim: error: --{option.replace('_', '-')}: must be a whole number "
                      ">= 1", file=sys.stderr)
                return EXIT_BAD_INPUT
        if getattr(args, "out", None) == "":
            print("fleetsim: error: --out: must not be empty (leave it out for the default "
                  "folder)", file=sys.stderr)
            return EXIT_BAD_INPUT
        with warnings.catch_warnings():
            warnings.simplefilter("always", FleetsimWarning)
            warnings.showwarning = _OneLineWarnings()
            return args.func(args)
    except FleetsimInputError as exc:
        print(f"fleetsim: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # The reader went away (`fleetsim show RUN | head`): nothing more to say, no error.
        # Python would complain again flushing stdout at exit: point it at /dev/null.
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as exc:
        # The run has cleaned up (with further signals ignored since the first); the process
        # is ending, so a third Ctrl-C must not turn this line into a traceback.
        _ignore_signals()
        print(_interrupted_line(exc, command), file=sys.stderr)
        return 128 + (getattr(exc, "signum", None) or signal.SIGINT)
    except OSError as exc:  # the file system said no: name the path it refused
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"fleetsim: error: {one_line(where)}{one_line(exc.strerror or exc)}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - a bug, but still no traceback for the user
        if os.environ.get("FLEETSIM_DEBUG"):
            raise
        print(f"fleetsim: internal error: {type(exc).__name__}: {exc} (a bug: please report "
              "it; FLEETSIM_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


def console() -> None:
    """The ``fleetsim`` command: :func:`main`, and its status as the exit status.

    Before the interpreter exits, every object is frozen out of the garbage collector's reach
    (:func:`gc.freeze`): the interpreter's last collections would walk all the objects numba,
    scipy and pandas made, a noticeable pause at the end of even a small run, for a process
    that is about to end. Destructors that reference counting runs still run, and every file a
    command writes is closed before it returns; only objects in reference cycles are left to
    the operating system. Only the command does this: :func:`main` called from Python leaves
    the caller's collector alone.

    The command also holds BLAS and OpenMP to one thread and turns NumPy's huge-page advice off,
    unless the user set them (:mod:`fleetsim.threads`, :func:`fleetsim.process.
    plain_pages_by_default`), gives PyArrow the same malloc (:func:`fleetsim.process.
    arrow_on_malloc`), keeps the memory a chunk frees for the next
    (:func:`fleetsim.process.keep_freed_memory`), and ``run`` freezes what its imports made
    once they are done (:func:`fleetsim.process.imports_without_collector`); :func:`main`
    called from Python leaves those alone too.
    """
    global _OWNS_PROCESS
    _OWNS_PROCESS = True
    try:
        # Before main() imports NumPy: the native thread pools read their settings as they load.
        one_thread_by_default()
        process.plain_pages_by_default()
        process.arrow_on_malloc()
        process.keep_freed_memory()
        status = main()
    except KeyboardInterrupt:  # before main() took the signals over: nothing was started
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("fleetsim: interrupted; nothing was written", file=sys.stderr)
        status = 128 + signal.SIGINT
    gc.freeze()
    sys.exit(status)


if __name__ == "__main__":
    console()
