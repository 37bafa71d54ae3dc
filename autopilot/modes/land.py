"""LAND (9): descend where the vehicle is, detect touchdown, disarm."""

from __future__ import annotations

from autopilot.modes.base import Descend, Mode


class Land(Mode):
    """Straight down at WPNAV_SPEED_DN, then LAND_SPEED below LAND_ALT_LOW, then disarm."""

    number = 9
    name = "LAND"
    requires_position = False
    """As ArduCopter, LAND works without a position (an EKF failsafe lands this way)."""

    def enter(self) -> str | None:
        """Start descending at the current horizontal position."""
        self.behaviour = Descend(self.ctx)
        return None

    @property
    def landing(self) -> bool:
        return not self.behaviour.done

    def update(self, dt: float) -> None:
        """Descend; once landed, idle (the vehicle disarms itself)."""
        if self.ctx.landed and not self.ctx.armed:
            self.ctx.set_idle()
            return
        self.behaviour.update(dt)
