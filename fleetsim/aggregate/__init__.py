"""The aggregate (DELTA / MOVES) method: the fleet as one average vehicle.

:mod:`~fleetsim.aggregate.average` walks the average vehicle along the run's clock (fleetsim's
convention); :mod:`~fleetsim.aggregate.moves` gives MOVES5's own multiday algorithm on the same
clock. Both take the run's :class:`~fleetsim.engine.timeline.Timeline`.
"""

from fleetsim.aggregate.average import (
    AverageVehicle,
    Curve,
    SoakPaths,
    aggregate_states,
    daily_vented,
    mixed,
    moves_daily_x,
    run_aggregate,
    soak_paths,
    vented,
    warming_steps,
)

__all__ = ["AverageVehicle", "Curve", "SoakPaths", "aggregate_states", "daily_vented", "mixed",
           "moves_daily_x", "run_aggregate", "soak_paths", "vented", "warming_steps"]
