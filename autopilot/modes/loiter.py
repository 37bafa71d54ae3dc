"""LOITER (5): hold the position where the mode was entered (no RC sticks to move it)."""

from __future__ import annotations

from autopilot.modes.base import Mode


class Loiter(Mode):
    """Brakes to a stop and holds that point and altitude."""

    number = 5
    name = "LOITER"
    armable = True

    def enter(self) -> str | None:
        """Remember the stopping point."""
        self.target = None if self.ctx.landed else self.ctx.stopping_point()
        return None

    def hold(self) -> bool:
        """Fly to the held point; idle on the ground or disarmed (False then)."""
        v = self.ctx
        if self.target is None or not v.armed:
            v.set_idle()
            return False
        v.set_setpoint(*self.target)
        return True

    def update(self, dt: float) -> None:
        """Hold the point, or idle on the ground."""
        self.hold()
