"""BRAKE (17): stop as fast as possible and hold. After a fence breach, also fly back inside."""

from __future__ import annotations

import math

from autopilot.modes.context import ModeContext
from autopilot.modes.loiter import Loiter

FENCE = "fence"
"""Brake origin: a fence breach (fly back inside once stopped, then resume `resume_mode`)."""
FAILSAFE = "failsafe"
"""Brake origin: the GCS failsafe (hold FS_GCS_HOLD, then land)."""
STOPPED_MPS = 0.3
STOPPED_S = 0.3
"""Stopped: slower than STOPPED_MPS horizontally for STOPPED_S."""
INSIDE_M = 0.3
"""Back inside: this close to the return point (and no longer in breach)."""


class Brake(Loiter):
    """Holds the stopping point; `origin` says who switched here (FENCE, FAILSAFE or None: a pilot)."""

    number = 17
    name = "BRAKE"
    armable = False

    def __init__(self, ctx: ModeContext, origin: str | None = None, resume_mode: int | None = None) -> None:
        super().__init__(ctx)
        self.origin = origin
        self.resume_mode = resume_mode

    def enter(self) -> str | None:
        """Hold the point where the vehicle can stop."""
        super().enter()
        self.stopped_s = 0.0
        self.held_s = 0.0
        self.returning = False
        return None

    def update(self, dt: float) -> None:
        """Hold; for a fence breach, once stopped fly to the nearest point inside, then resume."""
        if not self.hold():
            return
        v = self.ctx
        self.held_s += dt
        vel = v.velocity
        speed = math.hypot(vel[0], vel[1])
        self.stopped_s = self.stopped_s + dt if speed < STOPPED_MPS else 0.0
        if self.origin == FENCE:
            p = v.position
            if not self.returning and self.stopped_s > STOPPED_S:
                self.target = v.fence.inside_point(*p)
                self.returning = True
            elif self.returning and math.dist(self.target, p) < INSIDE_M and v.fence.breach(*p) is None:
                v.fence_returned(self.resume_mode, self.target)
        elif self.origin == FAILSAFE and self.held_s >= v.params["FS_GCS_HOLD"]:
            v.failsafe_hold_done()
