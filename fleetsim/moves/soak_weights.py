"""MOVES' weights of a cold-soaking fleet, as MOVES5 computes them from its sample vehicle-days.

Under ``[aggregate] convention = "moves"`` an activity run weights MOVES' average vehicle's soak
paths with these, so its aggregate is MOVES' HourlyTVV (docs/conventions.md, "MOVES' soak
weights"). Two tables, each ported from MOVES5's public source and named as MOVES names them:

* **coldSoakInitialHourFraction** (soak day 1): MOVES' Java ``TankTemperatureGenerator``
  (TTG-2 sampleVehicleTripByHour, TTG-3 hotSoakEventByHour, TTG-4 the key-off and minute-by-minute
  hot-soak tank temperatures, TTG-7 the cold-soak minutes): for each hour H, the share of the
  sample's *cold-soak minutes* in H whose cold soak began in hour I. A vehicle that did not
  start counts 60 minutes from hour 1; a trip's driving minutes and the hot-soak minutes after it
  (until its tank cools to within 3 °F of the cold-soak tank temperature) count nowhere. The
  shares of an hour sum to 1 over I, every vehicle parked since hour 1 included, whatever day
  its park began.
* **sampleVehicleSoaking** (soak days 2–5): MultidayTankVaporVentingCalculator.sql's section
  FillSampleVehicleSoaking: from the sample's first starts (``soakFraction`` of soak day 0, the
  share not yet started by hour H) and sampleVehicleSoakingDayBasis's F, the share of the fleet
  in soak day n at hour H. TVV-7 adds these *on top of* soak day 1's shares, which already hold
  every vehicle parked since hour 1: MOVES' weights of an hour sum to more than 1 (1.11 for its
  default sample). This is MOVES' own arithmetic, kept as MOVES computes it.

MOVES' quirks kept as MOVES has them, because its number depends on them: the trip table's own
``hourID`` column places a trip's first hour (316 trips that start on the hour sit an hour
earlier than their minutes say), a trip's later hours start at the minute after the hour's end
(so they count one minute fewer), Java ``float`` arithmetic in the temperatures, and every tank
temperature group of the source type counted once per vehicle.

References
----------
.. [1] EPA MOVES5, gov/epa/otaq/moves/master/implementation/ghg/TankTemperatureGenerator.java
   (createSampleVehicleTripByHour, createHotSoakEventByHour,
   calculateHotSoakAndOperatingTankTemperatures, calculateColdSoakInitialHourFractions).
.. [2] EPA MOVES5, database/MultidayTankVaporVentingCalculator.sql, sections
   FillSampleVehicleSoaking and TVV-7.
"""

from __future__ import annotations

import functools
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from fleetsim.moves.sample_days import basis_f, filled_soak_f, sample_tables
from fleetsim.moves.tables import moves_table

F32 = np.float32
#: MOVES' limit on a key-off tank temperature [°F] (TTG-4a).
MAX_KEY_OFF_F = F32(140.0)
#: A hot soak ends when the tank is within this of the cold-soak tank temperature [°F] (TTG-4b).
HOT_SOAK_MARGIN_F = 3


@dataclass(frozen=True)
class SoakWeights:
    """MOVES' weights of one dayID's hours, by hour index (MOVES' hourID − 1).

    ``initial[h, i]``: soak day 1's coldSoakInitialHourFraction of hour h for a soak begun in hour
    i (rows sum to 1 where the hour has cold-soak minutes). ``days[n − 2, h]``: sampleVehicleSoaking
    of soak day n = 2..5 at hour h.
    """

    initial: np.ndarray  # (24, 24)
    days: np.ndarray  # (4, 24)

    def total(self) -> np.ndarray:
        """Each hour's weights summed (1.11 for MOVES' default sample): the double count."""
        return self.initial.sum(axis=1) + self.days.sum(axis=0)


def trips_by_hour(trips) -> list[tuple]:
    """MOVES' TTG-2: each non-marker trip split into the hours it runs in.

    Rows ``(vehID, dayID, tripID, priorTripID, hourID, keyOnTime, keyOffTime, endOfHour,
    startOfTrip, endOfTrip)`` in MOVES' order (vehID, dayID, tripID, keyOnTime). The first hour
    is the table's ``hourID``; each next hour starts at the minute after the last one's end
    (``endOfHour + 1``) and its hourID wraps from 24 to 1 within the same day, as MOVES does.
    ``priorTripID`` is 0 for a day's first trip (one after a marker row, or with no prior trip).
    """
    rows = []
    markers = {(v, d, t) for v, d, t in trips.loc[trips.tripType == "M",
                                                  ["vehID", "dayID", "tripID"]].itertuples(False)}
    real = trips[trips.tripType != "M"].sort_values(["vehID", "dayID", "tripID", "keyontime"])
    for veh, day, trip, hour, prior, key_on, key_off in real[
            ["vehID", "dayID", "tripID", "hourID", "priorTripID", "keyontime",
             "keyOffTime"]].itertuples(index=False):
        prior = 0 if prior != prior or (veh, day, int(prior)) in markers else int(prior)
        key_on, key_off, hour = int(key_on), int(key_off), int(hour)
        end = (key_on // 60 + 1) * 60
        if key_off <= end:
            rows.append((veh, day, trip, prior, hour, key_on, key_off, end, 1, 1))
            continue
        rows.append((veh, day, trip, prior, hour, key_on, end, end, 1, 0))
        while True:
            hour = 1 if hour == 24 else hour + 1
            key_on, end = end + 1, end + 60
            done = key_off <= end
            rows.append((veh, day, trip, prior, hour, key_on, key_off if done else end, end, 0,
                         int(done)))
            if done:
                break
    return rows


def hot_soak_events(by_hour: list[tuple]) -> dict:
    """MOVES' TTG-3: each trip's hot soak, hour by hour, from its key-off.

    ``{(vehID, dayID, tripID): [(hourID, hotSoakBegin, hotSoakEnd), ...]}`` in hotSoakBegin order.
    A hot soak runs to the next trip's key-on, hour by hour; after a day's last trip, to the end of
    hourID 24.
    """
    next_on = {(r[0], r[1], r[3]): r[5] for r in by_hour if r[8] == 1 and r[3] > 0}
    events = {}
    for veh, day, trip, _prior, hour, _on, key_off, end, _start, end_of_trip in by_hour:
        if not end_of_trip:
            continue
        nxt = next_on.get((veh, day, trip))
        rows = [(hour, key_off, min(end, nxt) if nxt is not None else end)]
        ended = nxt is not None and nxt < end
        while not ended:
            if nxt is None:
                if hour == 24:
                    break
                stop = end + 60 + 1
            else:
                stop = nxt
            hour = 1 if hour == 24 else hour + 1
            begin, end = end + 1, end + 60
            ended = stop <= end
            rows.append((hour, begin, stop if ended else end))
        events[(veh, day, trip)] = rows
    return events


def hot_soak_minutes(by_hour: list[tuple], events: dict, rise: tuple[float, float],
                     ambient_f: np.ndarray, cold_soak_f: np.ndarray,
                     minutes: set | None = None) -> dict:
    """MOVES' TTG-4 for one tank temperature group: the hot-soak minutes of each vehicle and hour.

    Along each vehicle-day's chain of trips: the key-on tank temperature (the cold-soak tank
    temperature for a first trip, or after a hot soak that ended; else where the hot soak left
    it), the key-off ``T_on + (A + B·(95 − T_on))/1.2 · minutes/60`` (at most 140 °F), then the
    hot soak minute by minute, ``T = 1.4·ΣΔ/60 + T_off`` with ``Δ = ambient − T``, until
    ``T <= cold-soak + 3 °F``. In Java ``float``, as MOVES.

    Parameters
    ----------
    by_hour, events : list, dict
        :func:`trips_by_hour` and :func:`hot_soak_events`.
    rise : (float, float)
        TankTemperatureRise's tankTemperatureRiseTermA and tankTemperatureRiseTermB of the group.
    ambient_f, cold_soak_f : numpy.ndarray, shape (24,)
        ZoneMonthHour's temperature and MOVES' coldSoakTankTemperature [°F] by hourID − 1.

    minutes : set, optional
        Where to add each hot-soak minute as ``(vehID, hourID, minute)`` (MOVES'
        HotSoakTemperature rows, whose distinct (vehID, hotSoakTime) TTG-6 counts).

    Returns
    -------
    dict
        ``{(vehID, hourID): (count, first minute)}`` of the hot-soak minutes.
    """
    term_a, term_b = F32(rise[0]), F32(rise[1])
    ambient, cold = np.asarray(ambient_f, dtype=F32), np.asarray(cold_soak_f, dtype=F32)
    rows_of = defaultdict(list)  # (veh, day, prior trip) -> its trips' hour rows
    for row in by_hour:
        rows_of[(row[0], row[1], row[3])].append(row)
    out: dict = {}
    queue = [(key, None) for key in rows_of if key[2] == 0]
    while queue:
        key, carried = queue.pop()
        key_off = F32(0.0)
        for veh, day, trip, _prior, hour, on, off, _end, start, end_of_trip in sorted(
                rows_of.get(key, ()), key=lambda r: r[5]):
            if start:
                key_on = cold[hour - 1] if carried is None or carried <= -1000 else carried
            else:
                key_on = key_off
            key_off = F32(float(key_on) + ((float(term_a) + float(term_b) * (95.0 - float(key_on)))
                                           / 1.2) * ((off - on) / 60.0))
            key_off = min(key_off, MAX_KEY_OFF_F)
            if end_of_trip:
                left = _hot_soak(events.get((veh, day, trip), ()), key_off, ambient, cold,
                                 out, veh, minutes)
                queue.append(((veh, day, trip), left))
    return out


def _hot_soak(event, key_off, ambient, cold, out, veh, minutes=None):
    """One trip's hot soak minute by minute (TTG-4b); the tank temperature it ends at, −1000
    if it cooled to the cold soak. Counts the minutes into ``out``."""
    soak, delta_sum, rate = key_off, F32(0.0), F32(1.4)
    for hour, begin, end in event:
        t_air, t_cold = ambient[hour - 1], cold[hour - 1] + F32(HOT_SOAK_MARGIN_F)
        for minute in range(begin, end):
            soak = rate * delta_sum / F32(60.0) + key_off
            delta_sum = delta_sum + (t_air - soak)
            if not soak > t_cold:
                return F32(-1000.0)
            count, first = out.get((veh, hour), (0, minute))
            out[(veh, hour)] = (count + 1, min(first, minute))
            if minutes is not None:
                minutes.add((veh, hour, minute))
    return soak


def initial_hour_fractions(vehicles, by_hour: list[tuple], hot: list[dict]) -> np.ndarray:
    """MOVES' TTG-7 for one dayID: coldSoakInitialHourFraction[h, i] (see the module docstring).

    ``vehicles``: the dayID's vehIDs; ``hot``: :func:`hot_soak_minutes` of each of the source
    type's tank temperature groups (each counts every vehicle once).
    """
    trips = defaultdict(lambda: [None, 0])  # (veh, hourID) -> [first key-on, minutes driven]
    for veh, _day, _trip, _prior, hour, on, off, *_ in sorted(by_hour, key=lambda r: (r[0], r[4],
                                                                                      r[5])):
        cell = trips[(veh, hour)]
        cell[0] = on if cell[0] is None else cell[0]
        cell[1] += off - on
    minutes = np.zeros((24, 24))
    for veh in vehicles:
        for group in hot:
            initial = 0
            for h in range(24):
                first_on, driven = trips.get((veh, h + 1), (None, 0))
                soaked = group.get((veh, h + 1))
                if first_on is None and soaked is None:
                    minutes[h, initial] += 60
                    continue
                count = soaked[0] if soaked else 0
                if first_on is not None and (soaked is None or first_on < soaked[1]):
                    from_initial = first_on % 60
                    in_hour = 60 - from_initial - driven - count
                else:
                    from_initial, in_hour = 0, 60 - count - driven
                minutes[h, initial] += from_initial
                minutes[h, h] += in_hour
                initial = h
    total = minutes.sum(axis=1, keepdims=True)
    return np.where((minutes > 0) & (total > 0), minutes / np.where(total > 0, total, 1.0), 0.0)


def soaking_fractions(vehicles, trips, basis) -> np.ndarray:
    """MOVES' FillSampleVehicleSoaking for one dayID: sampleVehicleSoaking[n, h], n = 0..5.

    ``vehicles``: the dayID's vehIDs; ``trips``: their rows of sampleVehicleTrip; ``basis``:
    sampleVehicleSoakingDayBasis's F of soak days 2..5 (``sample_days.basis_f``). Soak day 0 is
    the share not yet started by the end of hour h (a vehicle's first start is the least
    ``hourID`` of its trips with a key-on); F1 is its hour-24 value, Fn = max(F(n−1), basis Fn)
    (``sample_days.filled_soak_f``), Γn their running product;
    ``D[n, 24] = Γn·(1 − F(n+1))`` (``Γ5`` for n = 5), ``D[1, 1] = D0[1] − D0[24]``,
    ``D[n, 1] = D[n − 1, 24]`` (n = 2..4), ``D[5, 1] = Γ4``, and between them
    ``D[n, h] = D[n, 1]·(P24 + (P1 − P24)·(D0[h] − D0[24])/(D0[1] − D0[24]))`` with
    ``P1 = 1``, ``P24 = D[n, 24]/D[n, 1]``.
    """
    started = trips[trips.keyontime.notna()].groupby("vehID").hourID.min()
    first = started.reindex(vehicles).dropna().astype(int)
    counts = np.bincount(first.to_numpy() - 1, minlength=24)[:24]
    out = np.zeros((6, 24))
    out[0] = (len(vehicles) - np.cumsum(counts)) / len(vehicles)
    f = [0.0, *filled_soak_f(out[0, 23], basis)]  # f[n] = Fn
    gamma = np.cumprod(f[1:])  # Γ1..Γ5
    d24 = [gamma[n - 1] * (1.0 - f[n + 1]) for n in range(1, 5)] + [gamma[4]]
    d1 = [out[0, 0] - out[0, 23], d24[0], d24[1], d24[2], gamma[3]]
    span = out[0, 0] - out[0, 23]
    shape = np.where(span > 0, (out[0] - out[0, 23]) / (span if span > 0 else 1.0), 0.0)
    for n in range(1, 6):
        p24 = d24[n - 1] / d1[n - 1] if d1[n - 1] > 0 else 0.0
        out[n] = d1[n - 1] * (shape * (1.0 - p24) + p24)
        out[n, 0], out[n, 23] = d1[n - 1], d24[n - 1]
    return out


def soak_weights(ambient_f, cold_soak_f, source_type: int = 21) -> dict[int, SoakWeights]:
    """MOVES' weights of each dayID (2 weekend, 5 weekday) for one zone-month's temperatures.

    From the bundled sample (``fleetsim/moves/data/README.md``); ``ambient_f`` and
    ``cold_soak_f`` by hourID − 1 [°F]. Computed once per profile (a few tenths of a second).
    """
    return _soak_weights(*_profile_key(ambient_f, cold_soak_f, source_type))


def _profile_key(ambient_f, cold_soak_f, source_type) -> tuple:
    """A zone-month's temperatures and the source type as a key of the caches below."""
    return (tuple(np.asarray(ambient_f, dtype=float)),
            tuple(np.asarray(cold_soak_f, dtype=float)), int(source_type))


@functools.cache
def _trip_hours(source_type: int) -> tuple[list, dict]:
    """The sample's trips by hour (TTG-2) and hot-soak events (TTG-3): no temperature in them."""
    by_hour = trips_by_hour(_sample(source_type)[1])
    return by_hour, hot_soak_events(by_hour)


@functools.lru_cache(maxsize=64)
def _soak_weights(ambient, cold, source_type):
    days, trips, basis = _sample(source_type)
    by_hour, events = _trip_hours(source_type)
    hot = [hot_soak_minutes(by_hour, events, rise, np.array(ambient), np.array(cold))
           for rise in tank_temperature_rises(source_type)]
    out = {}
    for day_id, group in days.groupby("dayID"):
        vehicles = group.vehID.to_numpy()
        mine = trips[trips.vehID.isin(vehicles) & (trips.dayID == day_id)]
        rows = [r for r in by_hour if r[1] == day_id]
        soaking = soaking_fractions(vehicles, mine, basis[int(day_id)])
        out[int(day_id)] = SoakWeights(initial_hour_fractions(vehicles, rows, hot),
                                       soaking[2:])
    return out


@functools.cache
def _sample(source_type: int = 21):
    """The source type's sample vehicle-days and trips (its own where fleetsim ships them,
    else the cars': :func:`fleetsim.moves.sample_days.sample_source_type`), and the basis F."""
    days, trips = sample_tables(source_type)
    return days, trips, {int(d): basis_f(int(d)) for d in days.dayID.unique()}


def tank_temperature_rises(source_type: int) -> list[tuple[float, float]]:
    """TankTemperatureRise (A, B) of each of the source type's tank temperature groups
    (SourceTypeModelYearGroup), as MOVES' TempVehAndTTG pairs every sample vehicle with each."""
    groups = moves_table("tanktemperaturegroups.csv")
    mine = groups[groups.sourceTypeID == source_type].sort_values("tankTemperatureGroupID")
    return [(float(a), float(b)) for a, b in mine[["tankTemperatureRiseTermA",
                                                    "tankTemperatureRiseTermB"]].to_numpy()]


@dataclass(frozen=True)
class ColdSoakActivity:
    """What MOVES' TTG-6 says of one dayID's hours, by hour index (MOVES' hourID − 1).

    ``cold_soak[h]``: MOVES' soakActivityFraction of opModeID 151, the share of the sample's
    parked minutes that are cold soak, ``(eMinutes − oMinutes − hotSoakOpModeCount) /
    (eMinutes − oMinutes)``; ``parked[h]``: the share of the sample's minutes parked,
    ``1 − oMinutes / eMinutes``.
    """

    cold_soak: np.ndarray  # (24,)
    parked: np.ndarray  # (24,)


def cold_soak_activity(ambient_f, cold_soak_f,
                       source_type: int = 21) -> dict[int, ColdSoakActivity]:
    """MOVES' TTG-6 on the bundled sample for one zone-month's temperatures, by dayID.

    ``eMinutes`` is 60 × the dayID's sample vehicle-days (those that never start included),
    ``oMinutes`` the minutes driven in the hour (sampleVehicleTripByHour, :func:`trips_by_hour`),
    ``hotSoakOpModeCount`` the distinct (vehicle, minute) pairs hot soaking in the hour over
    every tank temperature group (:func:`hot_soak_minutes`). On MOVES' off-network link, where
    sourceHours is SHP and no SHO joins, MOVES' opModeFraction of 151 is this
    soakActivityFraction × (1 − 0) (EvaporativeEmissionsOperatingModeDistributionGenerator).

    References
    ----------
    .. [1] EPA MOVES5, TankTemperatureGenerator.java, calculateSoakActivityFraction (TTG-6).
    .. [2] EPA MOVES5, EvaporativeEmissionsOperatingModeDistributionGenerator.java, step 010.
    """
    return _cold_soak_activity(*_profile_key(ambient_f, cold_soak_f, source_type))


@functools.lru_cache(maxsize=64)
def _cold_soak_activity(ambient, cold, source_type):
    days = _sample(source_type)[0]
    by_hour, events = _trip_hours(source_type)
    hot: set = set()
    for rise in tank_temperature_rises(source_type):
        hot_soak_minutes(by_hour, events, rise, np.array(ambient), np.array(cold), hot)
    day_of = dict(zip(days.vehID.to_numpy().tolist(), days.dayID.to_numpy().tolist()))
    out = {}
    for day_id, group in days.groupby("dayID"):
        e_minutes = 60.0 * len(group)
        o_minutes = np.zeros(24)
        for row in by_hour:
            if row[1] == day_id:
                o_minutes[row[4] - 1] += row[6] - row[5]
        hot_count = np.zeros(24)
        for veh, hour, _minute in hot:
            if day_of.get(veh) == day_id:
                hot_count[hour - 1] += 1
        parked = e_minutes - o_minutes
        out[int(day_id)] = ColdSoakActivity(
            cold_soak=np.divide(parked - hot_count, parked, out=np.zeros(24), where=parked > 0),
            parked=parked / e_minutes)
    return out
