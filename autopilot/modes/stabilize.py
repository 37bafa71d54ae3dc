"""STABILIZE (0): the boot mode. With no RC link the motors stay at idle when armed; not flyable."""

from __future__ import annotations

from autopilot.modes.base import Mode


class Stabilize(Mode):
    """Disarmed default; refuses to be entered in flight (there are no pilot sticks to fly it)."""

    number = 0
    name = "STABILIZE"
    requires_position = False
    armable = True

    def enter(self) -> str | None:
        """Only on the ground: in the air it would need RC sticks we do not have."""
        if not self.ctx.landed:
            return "Mode change failed: STABILIZE needs RC sticks, use GUIDED/LOITER"
        return None

    def update(self, dt: float) -> None:
        """Motors idle on the ground."""
        self.ctx.set_idle()
