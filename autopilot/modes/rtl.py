"""RTL (6): climb to RTL_ALT (if lower), fly home, hover RTL_LOIT_TIME, land, disarm."""

from __future__ import annotations

import math

from autopilot.safety.fence import TYPE_ALT_MAX
from autopilot.modes.base import Descend, Goto, Mode
from autopilot.modes.context import ModeContext

CLIMB_DONE_M = 0.2
"""The climb counts as done this close below RTL_ALT (the return flies level from there)."""
STOPPED_MPS = 0.3
"""Home is reached once this slow over it (then the RTL_LOIT_TIME hover starts)."""
ARRIVED_M = 0.3
"""How close above home the return must come."""


class ReturnToLaunch:
    """The RTL sequence, shared by RTL mode and AUTO's NAV_RETURN_TO_LAUNCH."""

    def __init__(self, v: ModeContext) -> None:
        self.ctx = v
        prm = v.params
        fence_top = prm["FENCE_ALT_MAX"] - max(prm["FENCE_MARGIN"], 0.5)
        want = prm["RTL_ALT"] / 100.0
        if prm["FENCE_ENABLE"] and int(prm["FENCE_TYPE"]) & TYPE_ALT_MAX:
            want = min(want, fence_top)  # as ArduPilot: never climb into the fence ceiling
        n, e, d = v.position
        self.alt = max(want, -d)
        speed = prm["RTL_SPEED"] / 100.0 or None
        self.phase = "climb"
        self.climb = Goto(v, (n, e, -self.alt), radius=1e9)
        self.back = Goto(v, (0.0, 0.0, -self.alt), radius=ARRIVED_M, speed=speed)
        self.loiter_s = 0.0
        self.land: Descend | None = None
        self.done = False

    def update(self, dt: float) -> bool:
        """Advance the sequence; True once landed."""
        v = self.ctx
        if self.phase == "climb":
            self.climb.update()
            if -v.position[2] >= self.alt - CLIMB_DONE_M:
                self.phase = "return"
        if self.phase == "return":
            if self.back.update() and math.hypot(v.velocity[0], v.velocity[1]) < STOPPED_MPS:
                self.phase = "loiter"
        if self.phase == "loiter":
            self.back.update()
            self.loiter_s += dt
            if self.loiter_s * 1000.0 >= v.params["RTL_LOIT_TIME"]:
                self.phase = "land"
                self.land = Descend(v, 0.0, 0.0)
        if self.phase == "land" and self.land is not None:
            self.done = self.land.update(dt)
        return self.done


class Rtl(Mode):
    """Return to home (the square's south-west corner) and land there."""

    number = 6
    name = "RTL"

    def enter(self) -> str | None:
        """Start the sequence from where the vehicle is."""
        self.seq = None if self.ctx.landed else ReturnToLaunch(self.ctx)
        return None

    @property
    def landing(self) -> bool:
        return self.seq is not None and self.seq.phase == "land" and not self.seq.done

    def update(self, dt: float) -> None:
        """Fly the sequence; idle once landed."""
        if self.seq is None or self.seq.done or not self.ctx.armed:
            self.ctx.set_idle()
            return
        self.seq.update(dt)
