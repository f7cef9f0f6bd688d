"""The obvious SimPy model of a parked fleet: the peer fleetsim's speed is measured against.

One SimPy process per vehicle, an hourly ``timeout``, Python floats, the same Wade–Reddy and
canister rules as fleetsim (docs/model.md §1, §3: warming loads and breaks through at f·K, cooling
backpurges by each day's own drops), and it records nothing but each vehicle's totals. It is
what a modeller would write first; fleetsim must beat it by two orders of magnitude end to end.

    python benchmarks/obvious_simpy.py 10000     # vehicles; prints veh-h/s and the totals
"""

from __future__ import annotations

import math
import sys
import time

import simpy

# MOVES' Wade–Reddy coefficients (low altitude): E0 and E10, blended by ethanol share.
COEFFS = {0: (0.00817, 0.2357, 0.0409), 10: (0.00875, 0.2056, 0.0430)}


def per_gallon(rvp_psi: float, ethanol_pct: float, t1: float, t2: float) -> float:
    if t2 <= t1:
        return 0.0
    w = min(10.0, ethanol_pct) / 10.0
    out = 0.0
    for level, share in ((0, 1.0 - w), (10, w)):
        a, b, c = COEFFS[level]
        out += share * a * math.exp(b * rvp_psi) * (math.exp(c * t2) - math.exp(c * t1))
    return max(out, 0.0)


def vehicle(env, temps, day_drop, headspace, capacity, bp, rvp, eth, totals):
    load = tvg_sum = tvv_sum = 0.0
    for h in range(1, len(temps)):
        yield env.timeout(1)
        t1, t2 = temps[h - 1], temps[h]
        if t2 > t1:
            g = headspace * per_gallon(rvp, eth, t1, t2)
            total = load + g
            load = min(total, capacity)
            tvg_sum += g
            tvv_sum += total - load
        elif t2 < t1:
            load *= (1.0 - bp) ** ((t1 - t2) / day_drop[(h - 1) // 24])
    totals.append((tvg_sum, tvv_sum))


def run(n: int, hours: int = 120) -> tuple[float, float, float]:
    """Seconds, mean TVG and mean TVV per vehicle of n vehicles over a 72–96 °F sine."""
    temps = [72.0 + 24.0 * (1 - math.cos(2 * math.pi * h / 24)) / 2 for h in range(hours + 1)]
    day_drop = [sum(max(0.0, temps[h - 1] - temps[h]) for h in range(24 * d + 1, 24 * d + 25))
                for d in range(-(-hours // 24))]
    env, totals = simpy.Environment(), []
    t0 = time.perf_counter()
    for i in range(n):
        headspace = 19.1 * 0.6 * (0.8 + 0.4 * ((i * 7919) % 1000) / 1000)
        capacity = 137.5 * (0.3 + 0.9 * ((i * 104729) % 1000) / 1000)
        env.process(vehicle(env, temps, day_drop, headspace, capacity, 0.238, 9.0, 10.0, totals))
    env.run()
    seconds = time.perf_counter() - t0
    return seconds, sum(t[0] for t in totals) / n, sum(t[1] for t in totals) / n


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    s, tvg, tvv = run(n)
    print(f"obvious SimPy model: {n:,} vehicles x 120 h in {s:.2f} s = {n * 120 / s:,.0f} veh-h/s"
          f" (TVG {tvg:.4f}, TVV {tvv:.4f} g/veh)")
