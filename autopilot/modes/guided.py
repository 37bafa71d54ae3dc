"""GUIDED (4): fly to the position target a GCS or companion computer sends; takeoff lives here.

A new target while the vehicle is moving makes the controller brake to a stop before it turns
(autopilot/control.py). That braking is not the planned deceleration of the current move: retargeted
while decelerating towards a target on the fence line, it stopped up to 0.45 m beyond the target, so
0.7 m outside the fence before any wind (the fence attack found it, docs/faults/fence.md). So a target
that arrives while braking now would stop outside the fence is held back ("pending") while the current
move decelerates as planned, and taken as soon as braking would stop inside; the latest pending target
wins. A target that arrives when the stop is inside, or at rest (slower than MOVING_MPS), is taken at
once, as ArduCopter does.
"""

from __future__ import annotations

import math

from autopilot.modes.base import Mode, Takeoff

Vec3 = tuple[float, float, float]
MOVING_MPS = 0.2
"""Only a vehicle faster than this is held back: one at rest outside (a fence moved under it) takes the target."""


class Guided(Mode):
    """Holds the latest accepted position target (refused targets leave it unchanged)."""

    number = 4
    name = "GUIDED"
    armable = True

    def enter(self) -> str | None:
        """Start by holding where the vehicle is (or, on the ground, idling)."""
        self.takeoff: Takeoff | None = None
        self.pending: Vec3 | None = None
        v = self.ctx
        self.target = None if v.landed else v.stopping_point()
        return None

    def start_takeoff(self, alt: float) -> None:
        """Climb to alt metres above home at the current horizontal position."""
        self.pending = None
        self.takeoff = Takeoff(self.ctx, alt)
        self.target = self.takeoff.target

    def set_target(self, north: float, east: float, down: float) -> None:
        """Replace the target (already fence-checked by the vehicle); held back while braking would leave the fence."""
        self.takeoff = None
        target = (north, east, down)
        if self.target is not None and self._stop_outside():
            self.pending = target
            return
        self.pending = None
        self.target = target

    def _stop_outside(self) -> bool:
        """True when, moving, braking now would bring the vehicle to rest outside the fence (beyond its tolerance)."""
        v = self.ctx
        if math.hypot(v.velocity[0], v.velocity[1]) < MOVING_MPS and abs(v.velocity[2]) < MOVING_MPS:
            return False
        return v.fence.check_target(*v.stopping_point()) is not None

    @property
    def taking_off(self) -> bool:
        return self.takeoff is not None and not self.takeoff.done

    def update(self, dt: float) -> None:
        """Track the target, or idle while landed with no takeoff."""
        v = self.ctx
        if self.takeoff is not None:
            if self.takeoff.update():
                self.takeoff = None
            return
        if self.target is None or not v.armed:
            v.set_idle()
            return
        if self.pending is not None and not self._stop_outside():
            self.target, self.pending = self.pending, None
        v.set_setpoint(*self.target)
