"""SET_POSITION_TARGET_LOCAL_NED and SET_POSITION_TARGET_GLOBAL_INT, read as ArduCopter reads them.

Only GUIDED takes targets; in any other mode they are ignored, as ArduCopter does (with a
STATUSTEXT at most every ``NOTE_EVERY_S`` wall-clock seconds per peer, so a pilot that forgot
to switch mode learns why nothing moves without being flooded).

Local frames (ArduCopter's ``handle_message_set_position_target_local_ned``):
- LOCAL_NED: absolute, from home (the local origin);
- LOCAL_OFFSET_NED: an offset from the current position, in north/east/down axes;
- BODY_NED and BODY_OFFSET_NED: an offset from the current position, x forward and y right
  of the current heading; BODY_OFFSET_NED also makes a given yaw relative to the heading.

An accepted target is echoed at once (after the next control step) in POSITION_TARGET_LOCAL_NED,
besides the regular stream, so a pilot learns "taken" as fast as it learns "refused" even
when the stream is thinned out at high speedups.

Only position targets are supported (the position bits of ``type_mask`` clear: 0x0DF8 and
the same with yaw, 0x09F8); velocity and acceleration fields are ignored. The Vehicle checks
every target against the fence; a refusal keeps the previous target and the Vehicle reports
it with a STATUSTEXT starting "Fence: " (severity WARNING), see docs/interfaces.md.
"""

from __future__ import annotations

import math
import time

from autopilot.mavlink.dialect import mavlink as M

# the vehicle numbers its modes as ArduCopter's custom_mode does, and the dialect names those
GUIDED = M.COPTER_MODE_GUIDED
NOTE_EVERY_S = 2.0
POS_IGNORE = 0b111  # POSITION_TARGET_TYPEMASK_X/Y/Z_IGNORE
YAW_IGNORE = 1 << 10
LOCAL_FRAMES = frozenset({M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_NED,
                          M.MAV_FRAME_BODY_OFFSET_NED})
GLOBAL_FRAMES = {
    M.MAV_FRAME_GLOBAL: False, M.MAV_FRAME_GLOBAL_INT: False,  # value: altitude is relative to home
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT: True, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: True,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT: True, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: True,  # flat terrain
}

def _note(ep, peer, text: str) -> None:
    """A rate-limited explanation of an ignored target (wall clock, per peer and text)."""
    notes = ep.__dict__.setdefault("_target_notes", {})
    now = time.monotonic()
    if now - notes.get((peer, text), -1e9) >= NOTE_EVERY_S:
        if len(notes) > 256:
            notes.clear()
        notes[(peer, text)] = now
        ep.statustext(M.MAV_SEVERITY_WARNING, text, peer)


def handle_position_target(ep, peer, msg) -> None:
    """Turn a SET_POSITION_TARGET_* into a GUIDED target of the vehicle (or explain why not)."""
    v = ep.vehicle
    if v.mode != GUIDED:
        _note(ep, peer, "Guided: target ignored, mode is not GUIDED")
        return
    if msg.type_mask & POS_IGNORE:
        _note(ep, peer, "Guided: only position targets are supported")
        return
    yaw = None if msg.type_mask & YAW_IGNORE or not math.isfinite(msg.yaw) else float(msg.yaw)
    frame = msg.coordinate_frame
    kind = "local" if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" else "global"
    # the Vehicle checks finiteness and the fence, and reports its refusals itself ("Fence: ...")
    if kind == "local":
        if frame not in LOCAL_FRAMES:
            _note(ep, peer, f"Guided: frame {frame} is not supported for local targets")
            return
        x, y, z = float(msg.x), float(msg.y), float(msg.z)
        if not all(math.isfinite(c) for c in (x, y, z)):
            _note(ep, peer, "Guided: target position is not a finite number")
            return
        n, e, d, yaw = v.local_target_from_frame(frame, x, y, z, yaw)
        if v.set_position_target_local(n, e, d, yaw).ok:
            ep.echo_target()
        return
    if frame not in GLOBAL_FRAMES:
        _note(ep, peer, f"Guided: frame {frame} is not supported for global targets")
        return
    lat, lon, alt = msg.lat_int * 1e-7, msg.lon_int * 1e-7, float(msg.alt)
    if v.set_position_target_global(lat, lon, alt, yaw, relative_alt=GLOBAL_FRAMES[frame]).ok:
        ep.echo_target()
