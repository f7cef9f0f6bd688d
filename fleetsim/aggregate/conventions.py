"""Which average vehicle each convention walks, and how its vented mass is weighted.

docs/model.md §8 ("MOVES' average vehicle", "Fuel types"):

* ``fleetsim``: the weighted means over the group's vehicles that burn the scenario's fuel
  (gasoline and E85 flex-fuel; diesel and electric vehicles generate no vapor), unscaled; the
  method's hourly TVG, TVV and backpurge are weighted by those vehicles' share of the group
  once, so they are means per vehicle of the whole group as the per-vehicle method's are.
* ``moves``, for a model year of a MOVES fleet: MOVES' stmyTVVCoeffs, Σ regClassFraction ×
  cumTVVCoeffs value with the regClass fractions of fuel type 1 (they sum to gasoline's share
  s, not to 1). So capacity, tank size, fill fraction, backpurge and leak fraction are each
  scaled by s (the headspace is the scaled tank times one minus the scaled fill), and the
  vented mass is then weighted by s once more. MOVES' own fuel type 5 (E85) row is a second
  average vehicle, scaled by E85's share and weighted by it again: this convention leaves it
  out, as its vented mass is of the order of the square of a share of a few per cent.
  A value the group gives itself (``canister_g = …``) replaces MOVES' table value, scaled
  by s the same way. Groups that are not MOVES model years keep fleetsim's vehicle.

The leak blend ``(1 − lf)·V(X) + lf·k·TVG`` of a MOVES model year takes the convention's lf;
under ``moves`` it is applied to the peak hour before the four tail hours take their share.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from fleetsim.aggregate.average import AverageVehicle
from fleetsim.config import MovesKey
from fleetsim.moves.fleet import LEAK_SHARES

#: The vehicle attributes MOVES averages, with their cumTVVCoeffs columns.
MOVES_COLUMNS = {"tank_gal": "tankSize", "fill_fraction": "tankFillFraction",
                 "backpurge_fraction": "backPurgeFactor"}


@dataclass(frozen=True)
class Weighting:
    """How a convention turns its average vehicle's path into the group's means per vehicle.

    Flows × ``share``; MOVES' leak blend with ``leak_fraction`` and ``leak_share`` (k).
    """

    share: float
    leak_fraction: float = 0.0
    leak_share: float = 0.0
    #: MOVES' own TVV-5 regClass by regClass (:meth:`fleetsim.config.MovesKey.reg_class_terms`):
    #: (weight, leak fraction, k, tvvEquation, regClassID) each, for a model year of several
    #: regClasses under MOVES' convention on MOVES' weights; empty otherwise
    reg_class_terms: tuple = ()
    #: the same weighting with every vehicle under I/M (MOVES' hourlyTVVIM; moves convention)
    im: Weighting | None = None

    @property
    def leak(self) -> tuple[float, float] | None:
        """(leak fraction, leak share k) of MOVES' blend, or None where nothing leaks."""
        return (self.leak_fraction, self.leak_share) if self.leak_fraction > 0 else None


def convention_vehicle(convention: str, moves: MovesKey | None,
                       vehicle: AverageVehicle) -> AverageVehicle:
    """Return the average vehicle ``convention`` walks (module docstring).

    ``vehicle`` holds the unscaled means over the vehicles that burn the fuel, its
    ``average_capacity_g`` the K̄ the method uses; ``moves.given`` names the attributes the group
    set itself.
    """
    if convention != "moves" or moves is None:
        return vehicle
    s, given = moves.gasoline_share, moves.given
    values = {name: (s * getattr(vehicle, name) if name in given
                     else moves.moves_average(column))
              for name, column in MOVES_COLUMNS.items()}
    if "headspace_gal" in given:  # no tank and fill of MOVES' to scale: the headspace itself
        headspace = s * vehicle.headspace_gal
    else:
        headspace = values["tank_gal"] * (1.0 - values["fill_fraction"])
    return dataclasses.replace(vehicle, headspace_gal=headspace,
                               average_capacity_g=s * vehicle.average_capacity_g, **values)


def weighting(convention: str, moves: MovesKey | None, venting_share: float) -> Weighting:
    """Return the convention's :class:`Weighting` of a group.

    The group's vehicles that burn the fuel are ``venting_share`` of its weight (module
    docstring).
    """
    if moves is None:
        return Weighting(venting_share)
    if convention == "moves":
        every = dataclasses.replace(moves, im_coverage=1.0)
        return Weighting(moves.gasoline_share, moves.moves_leak_fraction(), moves.leak_share,
                         moves.reg_class_terms(LEAK_SHARES),
                         Weighting(moves.gasoline_share, every.moves_leak_fraction(),
                                   moves.leak_share, every.reg_class_terms(LEAK_SHARES)))
    return Weighting(venting_share, moves.vehicle_leak_fraction, moves.leak_share)
