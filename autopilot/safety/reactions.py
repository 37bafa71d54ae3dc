"""What the vehicle does on its own to stay safe: fence breaches, the failsafes, disarming on the ground.

fence.py, failsafe.py, battery_failsafe.py and ekf_check.py detect (ArduPilot's AC_Fence, the GCS
heartbeat monitor, AP_BattMonitor and ekf_check); this module reacts, as ArduCopter's failsafe and
fence handlers do, switching modes through the one mode switch. Behaviour notes (ArduCopter-like unless said):
- a breach with FENCE_ACTION 4 brakes, flies back to the nearest point 0.5 m inside, then
  resumes the previous mode (GUIDED holds that point). Ours: ArduCopter stays in BRAKE;
- the GCS failsafe (FS_GCS_ENABLE 7, default) brakes, holds FS_GCS_HOLD simulated seconds, then
  lands; it watches only a GCS seen at least once, on the WALL clock;
- the battery failsafe (BATT_FS_LOW_ACT, BATT_FS_CRT_ACT: 1 land, 2 RTL) disarms a vehicle still on
  the ground, keeps a LAND landing (and an RTL for an RTL action), and lets a critical LAND
  interrupt a low RTL;
- the EKF failsafe (no horizontal position for 1 s: a GPS dropout longer than the estimator's
  dead reckoning) lands (FS_EKF_ACTION 1; 3 also from STABILIZE; 0 only reports) and keeps a LAND;
- takeoffs are refused while the mean wind is above TKOFF_WIND_MAX (wind_limit.py);
- armed and idle on the ground for DISARM_DELAY seconds, or touched down: disarm. Ours: idle also
  for AUTO_DISARM_WALL_S of wall-clock time, since the idle vehicle waits for its operator's next
  command (another process): at --speedup max DISARM_DELAY passes in a tenth of a second, before a
  takeoff sent over a slow link can arrive.
"""

from __future__ import annotations

from typing import Callable

from autopilot.safety import battery_failsafe as bfs
from autopilot.safety.arming import Arming
from autopilot.safety.ekf_check import EkfCheck, over_threshold
from autopilot.estimator import Estimator
from autopilot.events import StatusTexts
from autopilot.safety.gcs_failsafe import ACTION_BRAKE_LAND, ACTION_LAND, ACTION_RTL, GcsFailsafe
from autopilot.safety.fence import ACTION_BRAKE
from autopilot.safety.fence import ACTION_LAND as FENCE_LAND
from autopilot.safety.fence import ACTION_RTL as FENCE_RTL
from autopilot.safety.fence import Fence
from autopilot.hal import Aircraft
from autopilot.mav_enums import SEV_CRITICAL, SEV_INFO, SEV_WARNING
from autopilot.modes.switch import ModeSwitch
from autopilot.modes import AUTO, BRAKE, GUIDED, LAND, LOITER, RTL
from autopilot.modes.brake import FAILSAFE, FENCE, Brake
from autopilot.modes.guided import Guided
from autopilot.params import ParamTable
from autopilot.state import FlightState
from autopilot.safety.wind_limit import WindMonitor

AUTO_DISARM_WALL_S = 5.0
"""Wall-clock seconds an armed vehicle idles on the ground, besides DISARM_DELAY simulated ones, before auto-disarm."""
FENCE_REACTION = {ACTION_BRAKE: BRAKE, FENCE_RTL: RTL, FENCE_LAND: LAND}
"""FENCE_ACTION -> the mode a breach switches to (any other action only reports the breach)."""
RESUMABLE = (GUIDED, AUTO, LOITER)
"""Modes a fence recovery hands back to; from any other it ends in LOITER."""
EKF_LAND_EVEN_STABILIZE = 3
"""FS_EKF_ACTION 3: land even from a mode that does not need a position."""


class Safety:
    """Reacts to fence breaches and failsafes, and disarms after landing or when idle on the ground."""

    def __init__(self, state: FlightState, params: ParamTable, fence: Fence, failsafe: GcsFailsafe,
                 modes: ModeSwitch, arming: Arming, texts: StatusTexts, aircraft: Aircraft,
                 estimator: Estimator, battery: bfs.BatteryFailsafe, wind: WindMonitor,
                 sim_clock: Callable[[], float]) -> None:
        self.state = state
        self.aircraft = aircraft
        self.estimator = estimator
        self.sim_clock = sim_clock
        self.battery = battery
        self.ekf = EkfCheck()
        self.ekf_acted = False
        self.wind = wind
        self._last_check_s: float | None = None
        self.params = params
        self.fence = fence
        self.failsafe = failsafe
        self.modes = modes
        self.arming = arming
        self.texts = texts
        self._breached = False
        self._idle_wall_start: float | None = None

    @property
    def in_failsafe(self) -> bool:
        """True while any failsafe is in force (HEARTBEAT's system status is then CRITICAL)."""
        return self.failsafe.active or self.battery.level > bfs.NONE or self.ekf.bad

    def check(self) -> None:
        """The slow-rate checks: wind, fence breach (in flight), battery, EKF and the GCS heartbeat."""
        st = self.state
        now = self.sim_clock()
        dt = 0.0 if self._last_check_s is None else now - self._last_check_s
        self._last_check_s = now
        self.wind.update(*self.aircraft.wind_ne(), dt)
        if st.armed and not st.landed:
            self._check_fence()
        self._check_battery(now)
        self._check_ekf()
        ev = self.failsafe.check()
        if ev == "lost" and st.armed and not st.landed:
            self._gcs_failsafe()
        elif ev == "regained" and st.armed:
            self.texts.send(SEV_INFO, "GCS Failsafe Cleared")

    def _check_fence(self) -> None:
        mode = self.modes.current
        if isinstance(mode, Brake) and mode.origin == FENCE:
            return  # already recovering
        why = self.fence.breach(*self.state.est_pos)
        if why is None:
            self._breached = False
            return
        target = FENCE_REACTION.get(self.fence.config.action)
        if self._breached and (target is None or mode.number == target):
            return  # announced once per breach; RTL/LAND already on their way
        self._breached = True
        self.texts.send(SEV_CRITICAL, f"Fence breached: {why}")
        if target is None or mode.number == target or (mode.number in (LAND, RTL) and mode.landing):
            return
        if target == BRAKE:
            self.modes.switch(Brake(mode.ctx, origin=FENCE, resume_mode=mode.number), "fence breach")
        else:
            self.modes.switch(target, "fence breach")

    def fence_returned(self, resume_mode: int | None, where: tuple[float, float, float]) -> None:
        """BRAKE is back inside after a breach: resume the previous mode (GUIDED holds `where`)."""
        self.texts.send(SEV_INFO, "Fence: back inside")
        nxt = resume_mode if resume_mode in RESUMABLE else LOITER
        if not self.modes.switch(nxt, "back inside fence"):
            self.modes.switch(LOITER, "back inside fence")
        mode = self.modes.current
        if isinstance(mode, Guided):
            mode.set_target(*where)

    def _gcs_failsafe(self) -> None:
        action = self.failsafe.config.action
        mode = self.modes.current
        send = self.texts.send
        if mode.number == LAND or (mode.number == RTL and action != ACTION_LAND):
            send(SEV_CRITICAL, f"GCS Failsafe: heartbeat lost, continuing {mode.name}")
            return
        if action == ACTION_RTL:
            send(SEV_CRITICAL, "GCS Failsafe: heartbeat lost, RTL")
            self.modes.switch(RTL, "GCS failsafe")
        elif action == ACTION_LAND:
            send(SEV_CRITICAL, "GCS Failsafe: heartbeat lost, LAND")
            self.modes.switch(LAND, "GCS failsafe")
        elif action == ACTION_BRAKE_LAND:
            send(SEV_CRITICAL, "GCS Failsafe: heartbeat lost, BRAKE then LAND")
            self.modes.switch(Brake(mode.ctx, origin=FAILSAFE), "GCS failsafe")

    def _check_battery(self, now: float) -> None:
        b = self.aircraft.battery
        fs = self.battery
        level = fs.check(b.voltage_v, b.consumed_mah, now, self.state.armed)
        if level is None:
            return
        self.texts.send(SEV_WARNING, fs.text(level, b.voltage_v, b.consumed_mah))
        st, mode = self.state, self.modes.current
        if st.landed and not mode.taking_off:
            self.arming.disarm_now("Disarming: battery failsafe")  # as ArduCopter, on the ground
            return
        action = fs.config.action(level)
        if action == bfs.ACTION_RTL and mode.number not in (RTL, LAND):
            self.modes.switch(RTL, "battery failsafe")
        elif action == bfs.ACTION_LAND and mode.number != LAND and not (mode.number == RTL and mode.landing):
            self.modes.switch(LAND, "battery failsafe")

    def _check_ekf(self) -> None:
        est = self.estimator
        thresh = self.params["FS_EKF_THRESH"]
        vel, pos, _ = est.variances()
        ev = self.ekf.update(est.position_ok, over_threshold(vel, pos, thresh))
        send = self.texts.send
        if ev == "cleared" and self.ekf_acted:
            self.ekf_acted = False
            send(SEV_CRITICAL, "EKF Failsafe Cleared")
        if ev != "failsafe":
            return
        send(SEV_CRITICAL, "EKF variance")
        action = int(self.params["FS_EKF_ACTION"])
        mode = self.modes.current
        if not self.state.armed or action == 0 or mode.number == LAND or (mode.number == RTL and mode.landing):
            return  # a landing goes on (ArduCopter's LAND then flies without GPS)
        if not mode.requires_position and action != EKF_LAND_EVEN_STABILIZE:
            return
        if self.modes.switch(LAND, "EKF failsafe"):
            self.ekf_acted = True
            send(SEV_CRITICAL, "EKF Failsafe: changed to LAND Mode")

    def failsafe_hold_done(self) -> None:
        """BRAKE held for the failsafe's FS_GCS_HOLD: land."""
        self.modes.switch(LAND, "GCS failsafe")

    def touchdown(self) -> None:
        """The landing detector fired: landed, disarm."""
        self.state.landed = True
        self.texts.send(SEV_INFO, "Land complete")
        self.arming.disarm_now("Disarming: landed")

    def auto_disarm(self, dt: float) -> None:
        """Disarm when armed but idle on the ground for DISARM_DELAY (ArduCopter's auto-disarm)."""
        st = self.state
        if st.armed and st.landed and st.sp.idle:
            st.idle_s += dt
            now = self.failsafe.clock()
            if self._idle_wall_start is None:
                self._idle_wall_start = now
            delay = self.params["DISARM_DELAY"]
            if st.idle_s >= delay > 0 and now - self._idle_wall_start >= min(delay, AUTO_DISARM_WALL_S):
                self.arming.disarm_now("Disarming: idle on the ground")
        else:
            st.idle_s = 0.0
            self._idle_wall_start = None
