"""GUIDED (4): fly to the position target a GCS or companion computer sends; takeoff lives here."""

from __future__ import annotations

from autopilot.modes.base import Mode, Takeoff


class Guided(Mode):
    """Holds the latest accepted position target (refused targets leave it unchanged)."""

    number = 4
    name = "GUIDED"
    armable = True

    def enter(self) -> str | None:
        """Start by holding where the vehicle is (or, on the ground, idling)."""
        self.takeoff: Takeoff | None = None
        v = self.ctx
        self.target = None if v.landed else v.stopping_point()
        return None

    def start_takeoff(self, alt: float) -> None:
        """Climb to alt metres above home at the current horizontal position."""
        self.takeoff = Takeoff(self.ctx, alt)
        self.target = self.takeoff.target

    def set_target(self, north: float, east: float, down: float) -> None:
        """Replace the target (already fence-checked by the vehicle)."""
        self.takeoff = None
        self.target = (north, east, down)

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
        v.set_setpoint(*self.target)
