"""Helpers shared by the vehicle tests (no tests here): a vehicle in the air, a measured move."""

from __future__ import annotations

import math

from autopilot.modes import GUIDED
from autopilot.vehicle import Vehicle, VehicleConfig


class FakeClock:
    """An injectable wall clock the test advances by hand."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def ready(config: VehicleConfig | None = None, **kw) -> Vehicle:
    """A vehicle booted long enough for a GPS fix and a settled estimator, in GUIDED."""
    v = Vehicle(config, **kw)
    v.run_for(2.5)
    assert v.set_mode(GUIDED).ok
    return v


def airborne(alt: float = 5.0, config: VehicleConfig | None = None, **kw) -> Vehicle:
    """A vehicle hovering at `alt` m above home in GUIDED."""
    v = ready(config, **kw)
    assert v.arm().ok
    assert v.takeoff(alt).ok
    v.run_for(6.0)
    return v


def fly_move(v: Vehicle, dn: float, de: float, seconds: float = 3.0) -> tuple[float, float, float]:
    """Command a move from the current target; return (settle time to 0.1 m, overshoot, final error) of the TRUE position."""
    sp = v.sp
    n0, e0, d0 = sp.north, sp.east, sp.down
    tn, te = n0 + dn, e0 + de
    assert v.set_position_target_local(tn, te, d0).ok
    dist = math.hypot(dn, de)
    t0 = v.time_s
    settle, over, err = 0.0, 0.0, 0.0
    while v.time_s - t0 < seconds:
        v.run_for(v.ctrl_dt)
        n, e, _ = v.true_position_ned()
        err = math.hypot(tn - n, te - e)
        if err > 0.1:
            settle = v.time_s - t0
        over = max(over, ((n - n0) * dn + (e - e0) * de) / dist - dist)
    return settle, over, err
