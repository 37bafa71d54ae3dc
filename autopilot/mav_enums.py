"""The MAVLink numbers the autopilot uses as plain ints, and what a command answers.

The autopilot knows nothing of MAVLink bytes (autopilot/mavlink/ does), but its statustexts,
landed states, sensor bits, frames and command results are MAVLink's, so they are defined
once here with MAVLink's values.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

# MAV_SEVERITY
SEV_CRITICAL, SEV_ERROR, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 3, 4, 5, 6
# MAV_LANDED_STATE
LANDED_UNDEFINED, LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 0, 1, 2, 3, 4
# MAV_SYS_STATUS_SENSOR bits
SENSOR_GYRO, SENSOR_ACCEL, SENSOR_MAG, SENSOR_BARO, SENSOR_GPS = 1, 2, 4, 8, 32
SENSOR_LASER = 256  # the mailbox range sensor reports as a distance sensor
SENSOR_RATE_CTRL, SENSOR_ATT_CTRL, SENSOR_YAW_CTRL, SENSOR_Z_CTRL, SENSOR_XY_CTRL = 1024, 2048, 4096, 8192, 16384
SENSOR_MOTORS, SENSOR_GEOFENCE, SENSOR_AHRS, SENSOR_BATTERY, SENSOR_PREARM = 32768, 1 << 20, 1 << 21, 1 << 25, 1 << 28
# MAV_FRAME for position targets
FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9
GPS_FIX_3D = 3
"""GPS_FIX_TYPE_3D_FIX: the fix the estimator fuses and arming requires."""


class Result(IntEnum):
    """MAV_RESULT values (IGNORED is ours: a silently ignored input, e.g. a target outside GUIDED)."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    IGNORED = 100


class CommandResult(NamedTuple):
    """Outcome of a command: ok, a short human reason (already sent as STATUSTEXT if refused), the MAV_RESULT."""

    ok: bool
    reason: str
    result: Result


ACCEPTED = CommandResult(True, "", Result.ACCEPTED)


def as_int(x: object) -> int | None:
    """x as an int if it is an integral finite number, else None."""
    if isinstance(x, bool):
        return None
    if isinstance(x, int):
        return x
    if isinstance(x, float) and math.isfinite(x) and x == int(x):
        return int(x)
    return None


def finite(x: object) -> bool:
    """True for a finite int/float (not bool, not None, not a string)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
