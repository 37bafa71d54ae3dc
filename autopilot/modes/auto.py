"""AUTO (3): fly the stored mission: NAV_TAKEOFF, NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_RETURN_TO_LAUNCH."""

from __future__ import annotations

from autopilot import mission_items as m
from autopilot.mav_enums import SEV_INFO
from autopilot.modes.base import Descend, Goto, Mode, Takeoff
from autopilot.modes.context import ModeContext
from autopilot.modes.rtl import ReturnToLaunch

LAND_POINT_RADIUS_M = 0.3
"""NAV_LAND with a position: how close above it the descent starts."""


class Auto(Mode):
    """Runs the mission from its current item; reports MISSION_CURRENT and MISSION_ITEM_REACHED."""

    number = 3
    name = "AUTO"
    armable = True

    def enter(self) -> str | None:
        """Armed: refuse without a mission, or on the ground unless the next nav item is a takeoff."""
        v = self.ctx
        mis = v.mission
        self.speed: float | None = None
        if not mis.has_nav_items():
            if v.armed:
                return "Mode change failed: AUTO needs a mission"
            # disarmed: allowed (ArduCopter), the mission can be uploaded before arming
            self.item, self.behaviour, self.complete, self.hold = None, None, True, None
            return None
        if v.landed and v.armed:
            first = mis.first_nav(max(mis.current, 1))
            if first is None or first.command != m.NAV_TAKEOFF:
                return "Mode change failed: mission must start with a takeoff"
            why = v.takeoff_refusal("AUTO")
            if why:
                return why
        self.complete = False
        self._start_item(max(mis.current, 1))
        return None

    def restart(self, seq: int) -> None:
        """Jump to item seq (MISSION_SET_CURRENT / MISSION_START)."""
        self.complete = False
        self._start_item(max(seq, 1))

    def _start_item(self, seq: int) -> None:
        v = self.ctx
        mis = v.mission
        # DO_ commands are executed immediately on the way to the next nav item
        while True:
            item = mis.item(seq)
            if item is None or item.is_nav:
                break
            if item.command == m.DO_CHANGE_SPEED and item.param2 > 0:
                self.speed = item.param2
            seq += 1
        mis.current = min(seq, max(mis.count - 1, 0))
        self.item = item
        self.behaviour = None
        self.hold_s = 0.0
        self.arrived = False
        if item is None:
            self._finish()
            return
        v.mission_current_changed(mis.current)
        here = v.position
        target = v.item_target(item, (here[0], here[1], here[2]))
        if item.command == m.NAV_TAKEOFF:
            self.behaviour = Takeoff(v, max(-target[2], 0.5))
        elif item.command in (m.NAV_WAYPOINT, m.NAV_LOITER_TIME):
            self.behaviour = Goto(v, target, v.params["WPNAV_RADIUS"] / 100.0, self.speed)
        elif item.command == m.NAV_LAND:
            self.behaviour = _GotoThenLand(v, target if (item.x or item.y) else None, self.speed)
        elif item.command == m.NAV_RETURN_TO_LAUNCH:
            self.behaviour = ReturnToLaunch(v)

    def _finish(self) -> None:
        v = self.ctx
        if not self.complete:
            self.complete = True
            v.statustext(SEV_INFO, "Mission complete")
        self.hold = None if v.landed else v.stopping_point()

    @property
    def landing(self) -> bool:
        b = getattr(self, "behaviour", None)
        if isinstance(b, ReturnToLaunch):
            return b.phase == "land" and not b.done
        return isinstance(b, _GotoThenLand) and b.land is not None and not b.land.done

    @property
    def taking_off(self) -> bool:
        return isinstance(getattr(self, "behaviour", None), Takeoff) and not self.behaviour.done

    def update(self, dt: float) -> None:
        """Fly the current item; on completion report it and start the next."""
        v = self.ctx
        if self.complete or self.item is None:
            if self.hold is None or not v.armed:
                v.set_idle()
            else:
                v.set_setpoint(*self.hold)
            return
        item, b = self.item, self.behaviour
        if b is None:
            self._next()
            return
        if isinstance(b, (ReturnToLaunch, _GotoThenLand)):
            done = b.update(dt)
        else:
            done = b.update()
        if done and not self.arrived:
            self.arrived = True
            v.mission_item_reached(v.mission.current)
        if self.arrived:
            self.hold_s += dt
            wait = item.param1 if item.command in (m.NAV_WAYPOINT, m.NAV_LOITER_TIME) else 0.0
            if self.hold_s >= wait:
                if item.command in (m.NAV_LAND, m.NAV_RETURN_TO_LAUNCH):
                    self._finish()
                else:
                    self._next()

    def _next(self) -> None:
        self._start_item(self.ctx.mission.current + 1)


class _GotoThenLand:
    """NAV_LAND: fly to the given point at the current altitude (if any), then land."""

    def __init__(self, v: ModeContext, target: tuple[float, float, float] | None, speed: float | None) -> None:
        self.ctx = v
        self.goto = Goto(v, (target[0], target[1], v.position[2]), LAND_POINT_RADIUS_M, speed) if target else None
        self.land: Descend | None = None if self.goto else Descend(v)

    def update(self, dt: float) -> bool:
        if self.land is None:
            if self.goto.update():
                self.land = Descend(self.ctx, self.goto.target[0], self.goto.target[1])
            return False
        return self.land.update(dt)
