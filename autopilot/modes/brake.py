"""BRAKE (17): stop as fast as possible and hold. After a fence breach, also fly back inside."""

from __future__ import annotations

import math

from autopilot.modes.loiter import Loiter


class Brake(Loiter):
    """Holds the stopping point; `origin` says who switched here ('fence', 'failsafe' or None)."""

    number = 17
    name = "BRAKE"
    armable = False

    def enter(self) -> str | None:
        """Hold the point where the vehicle can stop."""
        super().enter()
        v = self.v
        self.origin: str | None = v.pending_origin
        self.resume_mode: int | None = v.pending_resume
        self.stopped_s = 0.0
        self.held_s = 0.0
        self.returning = False
        return None

    def update(self, dt: float) -> None:
        """Hold; for a fence breach, once stopped fly to the nearest point inside, then resume."""
        if not self.hold():
            return
        v = self.v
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
