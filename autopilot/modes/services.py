"""The vehicle's side of `autopilot.modes.context.ModeContext`: what the flight modes are given."""

from __future__ import annotations

from typing import Callable, Sequence

from autopilot import mission_items as msn
from autopilot.control import Controller
from autopilot.events import StatusTexts
from autopilot.safety.fence import Fence
from autopilot.hal import LocalFrame
from autopilot.mission_commands import MissionControl
from autopilot.params import ParamTable
from autopilot.safety.reactions import Safety
from autopilot.state import FlightState

Vec3 = tuple[float, float, float]


class ModeServices:
    """Implements ModeContext over the flight state, the controller and the vehicle's safety and mission parts."""

    def __init__(self, state: FlightState, params: ParamTable, mission: msn.Mission, fence: Fence,
                 geo: LocalFrame, home_alt_msl: float, controller: Controller, texts: StatusTexts,
                 safety: Safety, missions: MissionControl,
                 takeoff_refusal: Callable[[str], str | None]) -> None:
        self.state = state
        self.params = params
        self.mission = mission
        self.fence = fence
        self.geo = geo
        self.home_alt_msl = home_alt_msl
        self.controller = controller
        self.texts = texts
        self.safety = safety
        self.missions = missions
        self._takeoff_refusal = takeoff_refusal

    @property
    def armed(self) -> bool:
        """Motors armed."""
        return self.state.armed

    @property
    def landed(self) -> bool:
        """On the ground (not yet taken off, or touched down)."""
        return self.state.landed

    @property
    def position(self) -> Sequence[float]:
        """Estimated position NED, m."""
        return self.state.est_pos

    @property
    def velocity(self) -> Sequence[float]:
        """Estimated velocity NED, m/s."""
        return self.state.est_vel

    def item_target(self, item: msn.MissionItem, current: Vec3) -> Vec3:
        """Local NED target of a mission item (`current` fills what the item leaves open)."""
        return msn.item_target_ned(item, self.geo.to_ned, self.home_alt_msl, current)

    def set_setpoint(self, north: float, east: float, down: float, climb_rate: float | None = None,
                     speed_xy: float | None = None) -> None:
        """Fly to a local NED point (climb_rate overrides the vertical loop, m/s down +)."""
        st = self.state
        sp = st.sp
        sp.north, sp.east, sp.down = north, east, down
        sp.climb_rate = climb_rate
        sp.speed_xy = speed_xy
        sp.yaw = st.guided_yaw
        sp.motors_off = not st.armed
        sp.idle = False

    def set_idle(self) -> None:
        """Motors at idle if armed (off if disarmed), no attitude commands."""
        st = self.state
        sp = st.sp
        sp.motors_off = not st.armed
        sp.idle = True
        p = st.est_pos
        sp.north, sp.east, sp.down = p[0], p[1], p[2]

    def stopping_point(self) -> Vec3:
        """Where the vehicle comes to rest if it brakes now (along its reference path when flying)."""
        c = self.controller
        if c.active:
            return c.path.stopping_point(c.gains)
        p = self.state.est_pos
        return p[0], p[1], p[2]

    def statustext(self, severity: int, text: str) -> None:
        """Tell the ground station (MAV_SEVERITY)."""
        self.texts.send(severity, text)

    def touchdown(self) -> None:
        """The landing detector fired: landed, disarm."""
        self.safety.touchdown()

    def mission_current_changed(self, seq: int) -> None:
        """AUTO's current item changed."""
        self.missions.current_changed(seq)

    def mission_item_reached(self, seq: int) -> None:
        """AUTO reached an item."""
        self.missions.item_reached(seq)

    def fence_returned(self, resume_mode: int | None, where: Vec3) -> None:
        """BRAKE is back inside the fence at `where`: resume `resume_mode` (LOITER if not resumable)."""
        self.safety.fence_returned(resume_mode, where)

    def failsafe_hold_done(self) -> None:
        """BRAKE held for the GCS failsafe's FS_GCS_HOLD: land."""
        self.safety.failsafe_hold_done()

    def takeoff_refusal(self, what: str = "Takeoff") -> str | None:
        """Why a takeoff must not start now (the wind above TKOFF_WIND_MAX), or None."""
        return self._takeoff_refusal(what)
