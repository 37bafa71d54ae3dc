"""Flight plans of the fault campaign (no tests here), shared by the suite's short runs and bench/faults_*.py.

`weather_flight` flies one vehicle in wind: 1 m moves from the square's centre (settle time and
overshoot on the TRUE position), then the fence line downwind of the centre, held with the wind
pushing out, with 1 m moves along it; then it lands. The true fence excursion is tracked all along.
"""

from __future__ import annotations

import math

from faults_support import Autotest

ALT_M = 5.0
CENTRE = (20.0, 20.0, -ALT_M)
STEPS = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))
"""The 1 m moves, north, east, south, west, repeated."""


def downwind_edge(from_deg: float, centre: tuple[float, float] = CENTRE[:2], size: float = 40.0):
    """Where a line from the centre, downwind, meets the fence box (on the fence line itself)."""
    a = math.radians(from_deg)
    dn, de = -math.cos(a), -math.sin(a)  # the air moves away from where it blows from
    ts = [t for t in ((0.0 - centre[0]) / dn if dn < -1e-9 else None, (size - centre[0]) / dn if dn > 1e-9 else None,
                      (0.0 - centre[1]) / de if de < -1e-9 else None, (size - centre[1]) / de if de > 1e-9 else None)
          if t is not None]
    t = min(ts)
    n, e = centre[0] + t * dn, centre[1] + t * de
    return min(max(n, 0.0), size), min(max(e, 0.0), size), (-de, dn)


def weather_flight(at: Autotest, from_deg: float, moves: int = 8, edge_moves: int = 4,
                   window_s: float = 4.0, tolerance: float = 0.1) -> dict:
    """Fly the plan above; returns the moves' settle times and overshoots, and the largest true excursion."""
    at.watch_truth()
    at.takeoff(ALT_M)
    at.goto(*CENTRE, tolerance=0.3)
    origin = CENTRE
    settle, over = [], []
    for k in range(moves):
        dn, de = STEPS[k % 4]
        target = (origin[0] + dn, origin[1] + de, -ALT_M)
        s, o, _ = at.move(origin, target, window_s, tolerance)
        settle.append(s)
        over.append(o)
        origin = target
    n, e, along = downwind_edge(from_deg)
    edge = (n, e, -ALT_M)
    at.goto(*edge, tolerance=0.5)
    at.delay_sim(5.0)
    origin = edge
    for k in range(edge_moves):
        sign = 1.0 if k % 2 == 0 else -1.0  # back and forth along the fence line
        target = (min(max(origin[0] + sign * along[0], 0.0), 40.0), min(max(origin[1] + sign * along[1], 0.0), 40.0),
                  -ALT_M)
        at.move(origin, target, window_s)
        origin = target
    at.change_mode("LAND")
    at.wait_disarmed()
    return {"settle_s": settle, "overshoot_m": over, "excursion_m": at.max_excursion}
