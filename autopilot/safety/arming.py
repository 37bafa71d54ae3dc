"""Arming and disarming, with ArduPilot's pre-arm checks (AP_Arming's job)."""

from __future__ import annotations

from typing import Callable

from autopilot import mission_items as msn
from autopilot.safety.battery_failsafe import NONE as BATT_OK
from autopilot.safety.battery_failsafe import BatteryFailsafe
from autopilot.control import Controller
from autopilot.estimator import Estimator
from autopilot.events import StatusTexts
from autopilot.safety.fence import Fence
from autopilot.hal import Aircraft
from autopilot.mav_enums import ACCEPTED, GPS_FIX_3D, SEV_CRITICAL, SEV_INFO, CommandResult, Result
from autopilot.modes.switch import ModeSwitch
from autopilot.modes import GUIDED, LOITER
from autopilot.modes.auto import Auto
from autopilot.params import ParamTable
from autopilot.state import FlightState

MIN_ARM_BATTERY_PCT = 10.0
"""Arming needs at least this much charge left (ArduPilot's BATT_ARM_* checks, fixed here)."""


class Arming:
    """Pre-arm checks, arm, disarm (the flight loop and the landing detector disarm through `disarm_now`)."""

    def __init__(self, state: FlightState, params: ParamTable, aircraft: Aircraft, estimator: Estimator,
                 fence: Fence, mission: msn.Mission, modes: ModeSwitch, controller: Controller,
                 texts: StatusTexts, battery_failsafe: BatteryFailsafe,
                 takeoff_refusal: Callable[[str], str | None]) -> None:
        self.state = state
        self.params = params
        self.aircraft = aircraft
        self.estimator = estimator
        self.fence = fence
        self.mission = mission
        self.modes = modes
        self.controller = controller
        self.texts = texts
        self.battery_failsafe = battery_failsafe
        self.takeoff_refusal = takeoff_refusal

    def prearm_failures(self) -> list[str]:
        """Reasons arming would be refused right now (empty when ready)."""
        out = []
        g = self.aircraft.gps
        if g is None or g.fix_type < GPS_FIX_3D:
            out.append("PreArm: GPS 3D fix required")
        if not self.estimator.settled:
            out.append("PreArm: EKF not settled")
        if self.estimator.has_position and self.fence.breach(*self.state.est_pos):
            out.append("PreArm: Vehicle outside fence")
        if self.aircraft.battery.remaining_pct < MIN_ARM_BATTERY_PCT:
            out.append(f"PreArm: Battery below {MIN_ARM_BATTERY_PCT:.0f}%")
        bfs = self.battery_failsafe
        if bfs.level > BATT_OK:
            out.append("PreArm: Battery failsafe")  # ArduPilot's: only a reboot clears it
        if bfs.config.inverted():
            out.append("PreArm: Battery 1 voltage failsafe critical >= low")
        return out

    def arm(self, force: bool = False) -> CommandResult:
        """Arm the motors after the pre-arm checks (force or ARMING_CHECK=0 skips them)."""
        st, texts = self.state, self.texts
        if st.armed:
            return CommandResult(True, "Already armed", Result.ACCEPTED)
        mode = self.modes.current
        if not mode.armable:
            return texts.refuse("Arm: Mode not armable", Result.FAILED)
        if not force and self.params["ARMING_CHECK"]:
            fails = self.prearm_failures()
            if fails:
                for f in fails[1:]:
                    texts.send(SEV_CRITICAL, f)
                return texts.refuse(fails[0], Result.FAILED, SEV_CRITICAL)
        if isinstance(mode, Auto):
            first = self.mission.first_nav(max(self.mission.current, 1))
            if first is None or first.command != msn.NAV_TAKEOFF:
                return texts.refuse("Arm: AUTO mission must start with a takeoff", Result.FAILED)
            why = self.takeoff_refusal("Arm")  # arming in AUTO starts the mission's takeoff
            if why:
                return texts.refuse(why, Result.DENIED)
        st.armed = True
        st.landed = True
        st.idle_s = 0.0
        self.controller.reset()
        texts.send(SEV_INFO, "Arming motors")
        if isinstance(mode, Auto):
            mode.restart(max(self.mission.current, 1))
        elif mode.number in (GUIDED, LOITER):
            mode.enter()  # hold where it is now, as entering the mode armed would
        return ACCEPTED

    def disarm(self, force: bool = False) -> CommandResult:
        """Disarm; refused in flight unless force (ArduCopter's emergency stop)."""
        if not self.state.armed:
            return CommandResult(True, "Already disarmed", Result.ACCEPTED)
        if not self.state.landed and not force:
            return self.texts.refuse("Disarm: vehicle is flying (use LAND, or force)", Result.FAILED)
        self.disarm_now("Disarming motors")
        return ACCEPTED

    def disarm_now(self, text: str) -> None:
        """Stop the motors at once and say why."""
        sp = self.state.sp
        self.state.armed = False
        sp.motors_off = True
        sp.idle = True
        self.controller.reset()
        self.texts.send(SEV_INFO, text)
