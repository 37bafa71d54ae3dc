"""What every flight mode shares: the Mode interface and the small behaviours modes are built from."""

from __future__ import annotations

import math

from autopilot.modes.context import ModeContext

TAKEOFF_REACHED_M = 0.1
"""A takeoff is complete this close below its altitude (the climb's last centimetres are slow)."""
ARRIVED_VERTICAL_M = 0.3
"""Goto's vertical arrival tolerance."""
LANDED_ALT_M = 0.5
LANDED_SINK_MPS = 0.1
LANDED_STILL_S = 0.75
"""Land detector: below LANDED_ALT_M, sinking slower than LANDED_SINK_MPS for LANDED_STILL_S."""


class Mode:
    """A flight mode: entered (or refused), updated at the control rate, exited."""

    number = -1
    name = "UNKNOWN"
    requires_position = True
    """Refuse to enter without a settled position estimate."""
    armable = False
    """ArduCopter lets you arm in this mode."""

    def __init__(self, ctx: ModeContext) -> None:
        self.ctx = ctx

    def enter(self) -> str | None:
        """Prepare to run; return a refusal reason to stay in the previous mode."""
        return None

    def exit(self) -> None:
        """Leave the mode (nothing to undo by default)."""

    def update(self, dt: float) -> None:
        """One control step: write the vehicle's setpoint."""

    @property
    def landing(self) -> bool:
        """True while the mode is descending to land (MAV_LANDED_STATE_LANDING)."""
        return False

    @property
    def taking_off(self) -> bool:
        """True while the mode is climbing after a takeoff (MAV_LANDED_STATE_TAKEOFF)."""
        return False


class Takeoff:
    """Climb vertically from where the vehicle is to `alt` metres above home."""

    def __init__(self, v: ModeContext, alt: float) -> None:
        self.ctx = v
        n, e, _ = v.position
        self.target = (n, e, -alt)
        self.done = False

    def update(self) -> bool:
        """Hold the climb target; True once within 10 cm of the altitude."""
        v = self.ctx
        v.set_setpoint(*self.target)
        if not self.done and -v.position[2] >= -self.target[2] - TAKEOFF_REACHED_M:
            self.done = True
        return self.done


class Goto:
    """Fly to a local NED point and report arrival within a radius."""

    def __init__(self, v: ModeContext, target: tuple[float, float, float], radius: float,
                 speed: float | None = None) -> None:
        self.ctx = v
        self.target = target
        self.radius = radius
        self.speed = speed

    def update(self) -> bool:
        """Hold the target; True when inside the radius horizontally and 0.3 m vertically."""
        v = self.ctx
        v.set_setpoint(*self.target, speed_xy=self.speed)
        p = v.position
        return (math.hypot(self.target[0] - p[0], self.target[1] - p[1]) <= self.radius
                and abs(self.target[2] - p[2]) <= ARRIVED_VERTICAL_M)


class Descend:
    """The landing behaviour: descend at the current (or a given) horizontal position until touchdown, then disarm."""

    def __init__(self, v: ModeContext, north: float | None = None, east: float | None = None) -> None:
        self.ctx = v
        p = v.stopping_point()  # where it can stop: landing on the spot would mean braking hard
        self.north = p[0] if north is None else north
        self.east = p[1] if east is None else east
        self.still_s = 0.0
        self.done = False

    def update(self, dt: float) -> bool:
        """Descend (fast high up, LAND_SPEED low down); True once touched down and disarmed."""
        v = self.ctx
        if self.done or not v.armed:
            self.done = True
            v.set_idle()
            return True
        prm = v.params
        alt = -v.position[2]
        rate = prm["LAND_SPEED"] / 100.0
        if alt > prm["LAND_ALT_LOW"] / 100.0:
            rate = max(rate, prm["WPNAV_SPEED_DN"] / 100.0)
        v.set_setpoint(self.north, self.east, v.position[2], climb_rate=rate)
        # land detector: commanding a descent but not descending, close to the ground
        if alt < LANDED_ALT_M and v.velocity[2] < LANDED_SINK_MPS:
            self.still_s += dt
        else:
            self.still_s = 0.0
        if self.still_s >= LANDED_STILL_S:
            self.done = True
            v.touchdown()
        return self.done
