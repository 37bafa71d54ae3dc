"""GUIDED commands: takeoff and position targets (local frames, global, DO_REPOSITION), fence-checked.

Outside GUIDED a target is ignored silently, as ArduCopter does (ok False, Result.IGNORED); a
target outside the fence is refused ("Fence: ..." WARNING) and the previous one is kept. So is
one lower than GUID_ALT_MIN above home (ours: ArduCopter would fly into the ground; the fence
attack, docs/faults/fence.md, found the drone on the ground after such targets).
"""

from __future__ import annotations

import math
from typing import Callable

from autopilot.events import StatusTexts
from autopilot.safety.fence import Fence
from autopilot.hal import LocalFrame
from autopilot.mav_enums import (ACCEPTED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_LOCAL_NED,
                                 FRAME_LOCAL_OFFSET_NED, SEV_INFO, CommandResult, Result, finite)
from autopilot.modes.switch import ModeSwitch
from autopilot.modes import GUIDED
from autopilot.modes.guided import Guided
from autopilot.state import FlightState


class GuidedTargets:
    """Turns GUIDED commands into targets for the GUIDED mode."""

    def __init__(self, state: FlightState, modes: ModeSwitch, fence: Fence, geo: LocalFrame,
                 home_alt_msl: float, texts: StatusTexts,
                 takeoff_refusal: Callable[[], str | None] = lambda: None,
                 alt_min: Callable[[], float] = lambda: 0.0) -> None:
        self.state = state
        self.modes = modes
        self.fence = fence
        self.geo = geo
        self.home_alt_msl = home_alt_msl
        self.texts = texts
        self.takeoff_refusal = takeoff_refusal
        self.alt_min = alt_min

    def _flying_or_taking_off(self) -> bool:
        st = self.state
        return st.armed and not (st.landed and not self.modes.current.taking_off)

    def takeoff(self, alt_m: float) -> CommandResult:
        """NAV_TAKEOFF in GUIDED: climb to alt_m above home."""
        refuse = self.texts.refuse
        if not finite(alt_m):
            return refuse(f"Takeoff: altitude {alt_m!r} is not a number", Result.DENIED)
        alt = float(alt_m)
        if alt <= 0.0:
            return refuse(f"Takeoff: altitude {alt_m!r} must be a positive number of metres", Result.DENIED)
        mode = self.modes.current
        if not isinstance(mode, Guided):
            return refuse("Takeoff: switch to GUIDED first", Result.FAILED)
        if not self.state.armed:
            return refuse("Takeoff: arm first", Result.FAILED)
        if not self.state.landed:
            return refuse("Takeoff: already flying", Result.FAILED)
        why = self.takeoff_refusal()
        if why:
            return refuse(why, Result.DENIED)
        n, e, _ = self.state.est_pos
        c = self.fence.config
        # the climb is checked where it will end up: a vehicle at home sits on the box's edges
        why = self.fence.check_target(min(max(n, c.n_min), c.n_max), min(max(e, c.e_min), c.e_max), -alt)
        if why:
            return refuse(why, Result.DENIED)
        mode.start_takeoff(alt)
        self.texts.send(SEV_INFO, f"Takeoff to {alt:.1f} m")
        return ACCEPTED

    def set_position_target_local(self, north: float, east: float, down: float,
                                  yaw: float | None = None) -> CommandResult:
        """GUIDED position target in absolute LOCAL_NED (yaw in rad, None = keep heading)."""
        if not (finite(north) and finite(east) and finite(down)):
            return self.texts.refuse("Guided: target has NaN, infinite or non-numeric fields", Result.DENIED)
        n, e, d = float(north), float(east), float(down)
        mode = self.modes.current
        if not isinstance(mode, Guided):
            return CommandResult(False, "Guided: not in GUIDED mode", Result.IGNORED)
        if not self._flying_or_taking_off():
            return self.texts.refuse("Guided: take off first", Result.FAILED)
        why = self.fence.check_target(n, e, d)
        if why:
            return self.texts.refuse(why, Result.DENIED)
        floor = self.alt_min()
        if -d < floor:
            return self.texts.refuse(f"Guided: altitude {-d:.1f} m is below GUID_ALT_MIN {floor:g} m", Result.DENIED)
        if yaw is not None and finite(yaw):
            self.state.guided_yaw = float(yaw)
        mode.set_target(n, e, d)
        return ACCEPTED

    def local_target_from_frame(self, frame: int, x: float, y: float, z: float,
                                yaw: float | None = None) -> tuple[float, float, float, float | None]:
        """Convert a SET_POSITION_TARGET_LOCAL_NED position to absolute LOCAL_NED (ArduCopter's rules)."""
        if frame == FRAME_LOCAL_NED:
            return x, y, z, yaw
        p = self.state.est_pos
        if frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
            psi = self.state.est_att[2]
            c, s = math.cos(psi), math.sin(psi)
            x, y = x * c - y * s, x * s + y * c
            if yaw is not None:
                yaw = psi + yaw
        elif frame != FRAME_LOCAL_OFFSET_NED:
            raise ValueError(f"frame {frame} is not a local frame (use 1, 7, 8 or 9)")
        return p[0] + x, p[1] + y, p[2] + z, yaw

    def set_position_target_global(self, lat: float, lon: float, alt: float, yaw: float | None = None,
                                   relative_alt: bool = True) -> CommandResult:
        """GUIDED target in lat/lon (deg) and altitude (relative to home, or MSL)."""
        if not all(finite(v) for v in (lat, lon, alt)):
            return self.texts.refuse("Guided: target has NaN or infinite fields", Result.DENIED)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            return self.texts.refuse(f"Guided: lat/lon ({lat}, {lon}) out of range", Result.DENIED)
        n, e, _ = self.geo.to_ned(lat, lon, self.home_alt_msl)
        d = -alt if relative_alt else self.home_alt_msl - alt
        return self.set_position_target_local(n, e, d, yaw)

    def reposition(self, lat: float, lon: float, alt_rel: float, yaw: float | None = None,
                   change_mode: bool = True) -> CommandResult:
        """DO_REPOSITION: fly to a location in GUIDED (switching to GUIDED if allowed)."""
        if not self._flying_or_taking_off():
            return self.texts.refuse("Reposition: take off first", Result.FAILED)
        if self.modes.current.number != GUIDED:
            if not change_mode:
                return self.texts.refuse("Reposition: not in GUIDED mode", Result.FAILED)
            res = self.modes.request(GUIDED)
            if not res.ok:
                return res
        if not finite(alt_rel):
            alt_rel = -self.state.est_pos[2]  # DO_REPOSITION: NaN altitude means "keep the current one"
        return self.set_position_target_global(lat, lon, alt_rel, yaw, True)
