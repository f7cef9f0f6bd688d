"""fleetsim: agent-based simulation of evaporative emissions from parked vehicle fleets.

Public API: :func:`tank_vapor_generated`, :class:`Hyperbola`, :func:`load_scenario`, :func:`run`.
"""

__version__ = "0.1.0"

from fleetsim.errors import FleetsimInputError  # noqa: E402
from fleetsim.physics.hyperbola import Hyperbola, HyperbolaBlend  # noqa: E402
from fleetsim.physics.vapor import tank_vapor_generated  # noqa: E402
from fleetsim.scenario import load_scenario, parse_scenario  # noqa: E402


def run(scenario, out_dir=None, **options):
    """Run a scenario (a :class:`~fleetsim.scenario.Scenario` or a path); see
    :func:`fleetsim.runner.run` for the options. Returns a :class:`~fleetsim.runner.RunResult`
    whose tables (``vehicles``, ``vehicle_daily``, ``fleet_hourly``, ``curves``, ``fits``,
    ``comparison``, ``traces``) are pandas DataFrames read from the run's Parquet files."""
    from fleetsim.runner import run as _run

    if not hasattr(scenario, "groups"):
        scenario = load_scenario(scenario)
    return _run(scenario, out_dir, **options)


__all__ = ["FleetsimInputError", "Hyperbola", "HyperbolaBlend", "load_scenario",
           "parse_scenario", "run", "tank_vapor_generated"]
