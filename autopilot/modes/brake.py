"""BRAKE (17): stop as fast as possible and hold. After a fence breach, also fly back inside."""

from __future__ import annotations

import math

from autopilot.modes.base import Mode


class Brake(Mode):
    """Holds the stopping point; `origin` says who switched here ('fence', 'failsafe' or None)."""

    number = 17
    name = "BRAKE"

    def enter(self) -> str | None:
        """Hold the point where the vehicle can stop."""
        v = self.v
        self.origin: str | None = v.pending_origin
        self.resume_mode: int | None = v.pending_resume
        self.target = None if v.landed else v.stopping_point()
        self.stopped_s = 0.0
        self.held_s = 0.0
        self.returning = False
        return None

    def update(self, dt: float) -> None:
        """Hold; for a fence breach, once stopped fly to the nearest point inside, then resume."""
        v = self.v
        if self.target is None or not v.armed:
            v.set_idle()
            return
        v.set_setpoint(*self.target)
        self.held_s += dt
        speed = math.hypot(*v.est_vel[:2])
        self.stopped_s = self.stopped_s + dt if speed < 0.3 else 0.0
        if self.origin == "fence":
            p = v.est_pos
            if not self.returning and self.stopped_s > 0.3:
                self.target = v.fence.inside_point(*p)
                self.returning = True
            elif self.returning and math.dist(self.target, p) < 0.3 and v.fence.breach(*p) is None:
                v.fence_returned(self.resume_mode, self.target)
        elif self.origin == "failsafe" and self.held_s >= v.params["FS_GCS_HOLD"]:
            v.failsafe_hold_done()
