"""The vehicle's mission commands: store (fence-checked), download, clear, set current, start; AUTO's reports.

Item 0 is home and never flown; AUTO (autopilot/modes/auto.py) flies from item 1 and reports
through `current_changed` / `item_reached` ("Reached command #N").
"""

from __future__ import annotations

from autopilot import mission_items as msn
from autopilot.events import Hook, StatusTexts
from autopilot.safety.fence import Fence
from autopilot.hal import LocalFrame
from autopilot.mav_enums import ACCEPTED, SEV_INFO, CommandResult, Result, as_int
from autopilot.modes.switch import ModeSwitch
from autopilot.modes import AUTO, LOITER
from autopilot.modes.auto import Auto
from autopilot.state import FlightState, Home

CHECK_FROM = (0.0, 0.0, -1.0)
"""An upload is fence-checked before anyone knows where the vehicle will be: an item that leaves
its altitude open (z = 0, "keep the current one") is checked at 1 m above home."""
LAND_CHECK_DOWN = -1.0
"""A NAV_LAND is checked 1 m above its point: it ends on the ground, whatever altitude it carries."""


class MissionControl:
    """Mission storage commands and the reports of AUTO."""

    def __init__(self, state: FlightState, mission: msn.Mission, modes: ModeSwitch, fence: Fence,
                 geo: LocalFrame, home: Home, texts: StatusTexts, on_current: Hook, on_reached: Hook) -> None:
        self.state = state
        self.mission = mission
        self.modes = modes
        self.fence = fence
        self.geo = geo
        self.home = home
        self.texts = texts
        self.on_current = on_current
        self.on_reached = on_reached

    def _auto_in_flight(self) -> bool:
        st = self.state
        return isinstance(self.modes.current, Auto) and st.armed and not st.landed

    def set_mission(self, items: list[msn.MissionItem]) -> CommandResult:
        """Store a mission (item 0 = home); refused with a reason if an item is invalid or outside the fence."""
        items = list(items)
        why = msn.validate_items(items)
        if why is None:
            for it in items[1:]:
                if it.is_nav and it.command != msn.NAV_RETURN_TO_LAUNCH and (it.x or it.y or it.frame == msn.FRAME_LOCAL_NED):
                    n, e, d = msn.item_target_ned(it, self.geo.to_ned, self.home.alt_msl_m, CHECK_FROM)
                    if it.command == msn.NAV_LAND:
                        d = LAND_CHECK_DOWN
                    f = self.fence.check_target(n, e, d)
                    if f:
                        why = f"{f} (mission item {it.seq})"
                        break
        if why:
            return self.texts.refuse(why, Result.DENIED)
        if self._auto_in_flight():
            self.mission.set(items)
            self.modes.switch(LOITER, "mission replaced")
        else:
            self.mission.set(items)
        self.on_current(self.mission.current)
        return ACCEPTED

    def mission_items(self) -> list[msn.MissionItem]:
        """The mission for download: item 0 is the current home, there even with no mission (ArduPilot's way)."""
        h = self.home
        # DroneKit reads home_location from it and appends to a downloaded mission after it
        home = msn.MissionItem(0, msn.NAV_WAYPOINT, msn.FRAME_GLOBAL, x=h.lat_deg, y=h.lon_deg, z=h.alt_msl_m)
        return [home] + [msn.MissionItem(**vars(it)) for it in self.mission.items[1:]]

    def clear_mission(self) -> CommandResult:
        """Delete the mission (AUTO, if flying, falls back to LOITER)."""
        if self._auto_in_flight():
            self.modes.switch(LOITER, "mission cleared")
        self.mission.clear()
        return ACCEPTED

    def set_mission_current(self, seq: int) -> CommandResult:
        """MISSION_SET_CURRENT: make `seq` the current item (jumps there in AUTO)."""
        n = as_int(seq)
        if n is None or not 0 <= n < self.mission.count:
            return self.texts.refuse(f"Mission: no item {seq}", Result.DENIED)
        seq = max(n, 1) if self.mission.count > 1 else 0
        self.mission.current = seq
        mode = self.modes.current
        if isinstance(mode, Auto):
            mode.restart(seq)
        else:
            self.on_current(seq)
        return ACCEPTED

    def start_mission(self, first: int | None = None) -> CommandResult:
        """MISSION_START: switch to AUTO and fly from `first` (default the current item)."""
        if not self.mission.has_nav_items():
            return self.texts.refuse("Mission: no mission to start", Result.FAILED)
        f = as_int(first)
        if f is not None and 1 <= f < self.mission.count:
            self.mission.current = f
        mode = self.modes.current
        if isinstance(mode, Auto):
            ctx = mode.ctx
            why = ctx.takeoff_refusal("Mission") if ctx.armed and ctx.landed else None
            if why:
                return self.texts.refuse(why, Result.DENIED)
            mode.restart(self.mission.current)
            return ACCEPTED
        return self.modes.request(AUTO)

    def current_changed(self, seq: int) -> None:
        """AUTO's current item changed."""
        self.on_current(seq)

    def item_reached(self, seq: int) -> None:
        """AUTO reached an item."""
        self.texts.send(SEV_INFO, f"Reached command #{seq}")
        self.on_reached(seq)

