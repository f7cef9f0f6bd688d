"""fleetsim: agent-based simulation of evaporative emissions from parked vehicle fleets.

Public API: :func:`tank_vapor_generated`, :class:`Hyperbola`, :func:`load_scenario`, :func:`run`,
:func:`open_run` (a finished run's result, from its folder) and :func:`run_sweep`.
"""

import importlib
import os

from fleetsim.version import __version__  # noqa: F401 - the package's version

#: The public names and the modules they live in, imported on first use (PEP 562): importing
#: ``fleetsim`` (as the command line does before anything else) loads no NumPy, so the command
#: can still set the native libraries' thread settings (:mod:`fleetsim.threads`).
_PUBLIC = {"FleetsimInputError": "fleetsim.errors", "Hyperbola": "fleetsim.physics.hyperbola",
           "HyperbolaBlend": "fleetsim.physics.hyperbola",
           "tank_vapor_generated": "fleetsim.physics.vapor",
           "load_scenario": "fleetsim.scenario", "parse_scenario": "fleetsim.scenario",
           "open_run": "fleetsim.runner"}


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'fleetsim' has no attribute {name!r}")
    value = getattr(importlib.import_module(_PUBLIC[name]), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *_PUBLIC})


def run(scenario, out_dir=None, **options):
    """Run a scenario (a :class:`~fleetsim.scenario.Scenario` or a path); see
    :func:`fleetsim.runner.run` for the options. Returns a :class:`~fleetsim.runner.RunResult`
    whose tables (``vehicles``, ``vehicle_daily``, ``fleet_hourly``, ``curves``, ``fits``,
    ``comparison``, ``traces``) are pandas DataFrames read from the run's Parquet files."""
    from fleetsim.runner import run as _run
    from fleetsim.scenario import Scenario, load_scenario

    if not isinstance(scenario, Scenario):
        if not isinstance(scenario, str | os.PathLike):
            from fleetsim.errors import FleetsimInputError

            raise FleetsimInputError(f"scenario: must be a Scenario (fleetsim.load_scenario) or "
                                     f"the path of a scenario file, got {type(scenario).__name__}")
        scenario = load_scenario(scenario)
    return _run(scenario, out_dir, **options)


def run_sweep(sweep, out=None, **options):
    """Run a sweep file (every point, then the sweep's summary) from Python: the options of
    :func:`fleetsim.sweep.run_sweep_file` (the fields of
    :class:`~fleetsim.sweep.SweepArguments`: ``force``, ``engine``, ``workers``, ``scheduler``,
    ``figures``, ``figure_formats``, ``dpi``). Returns a
    :class:`~fleetsim.sweep.SweepResult` (``path``, ``summary``)."""
    from fleetsim.sweep import run_sweep_file

    return run_sweep_file(sweep, out=out, **options)


__all__ = ["FleetsimInputError", "Hyperbola", "HyperbolaBlend", "load_scenario", "open_run",
           "parse_scenario", "run", "run_sweep", "tank_vapor_generated"]
