"""What the vehicle does on its own to stay safe: fence breaches, the GCS failsafe, disarming on the ground.

fence.py and failsafe.py detect (ArduPilot's AC_Fence and the GCS heartbeat monitor); this
module reacts, as ArduCopter's failsafe and fence handlers do, switching modes through the
one mode switch. Behaviour notes (ArduCopter-like unless said):
- a breach with FENCE_ACTION 4 brakes, flies back to the nearest point 0.5 m inside, then
  resumes the previous mode (GUIDED holds that point). Ours: ArduCopter stays in BRAKE;
- the GCS failsafe (FS_GCS_ENABLE 7, default) brakes, holds FS_GCS_HOLD simulated seconds, then
  lands; it watches only a GCS seen at least once, on the WALL clock;
- armed and idle on the ground for DISARM_DELAY seconds, or touched down: disarm. Ours: idle also
  for AUTO_DISARM_WALL_S of wall-clock time, since the idle vehicle waits for its operator's next
  command (another process): at --speedup max DISARM_DELAY passes in a tenth of a second, before a
  takeoff sent over a slow link can arrive.
"""

from __future__ import annotations

from autopilot.arming import Arming
from autopilot.events import StatusTexts
from autopilot.failsafe import ACTION_BRAKE_LAND, ACTION_LAND, ACTION_RTL, GcsFailsafe
from autopilot.fence import ACTION_BRAKE
from autopilot.fence import ACTION_LAND as FENCE_LAND
from autopilot.fence import ACTION_RTL as FENCE_RTL
from autopilot.fence import Fence
from autopilot.mav_enums import SEV_CRITICAL, SEV_INFO
from autopilot.mode_switch import ModeSwitch
from autopilot.modes import AUTO, BRAKE, GUIDED, LAND, LOITER, RTL
from autopilot.modes.brake import FAILSAFE, FENCE, Brake
from autopilot.modes.guided import Guided
from autopilot.params import ParamTable
from autopilot.state import FlightState

AUTO_DISARM_WALL_S = 5.0
"""Wall-clock seconds an armed vehicle idles on the ground, besides DISARM_DELAY simulated ones, before auto-disarm."""
FENCE_REACTION = {ACTION_BRAKE: BRAKE, FENCE_RTL: RTL, FENCE_LAND: LAND}
"""FENCE_ACTION -> the mode a breach switches to (any other action only reports the breach)."""
RESUMABLE = (GUIDED, AUTO, LOITER)
"""Modes a fence recovery hands back to; from any other it ends in LOITER."""


class Safety:
    """Reacts to fence breaches and GCS failsafes, and disarms after landing or when idle on the ground."""

    def __init__(self, state: FlightState, params: ParamTable, fence: Fence, failsafe: GcsFailsafe,
                 modes: ModeSwitch, arming: Arming, texts: StatusTexts) -> None:
        self.state = state
        self.params = params
        self.fence = fence
        self.failsafe = failsafe
        self.modes = modes
        self.arming = arming
        self.texts = texts
        self._breached = False
        self._idle_wall_start: float | None = None

    def check(self) -> None:
        """The slow-rate checks: fence breach (in flight) and the GCS heartbeat."""
        st = self.state
        if st.armed and not st.landed:
            self._check_fence()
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
