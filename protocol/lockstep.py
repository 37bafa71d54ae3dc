"""The lockstep grant on the wire: COMMAND_LONG MAV_CMD_USER_1 "run until time_boot_ms T" and its answer.

Defined once here for the vehicle (autopilot/mavlink/lockstep.py) and the pilot
(mavclient/lockstep_client.py); the protocol is described in docs/interfaces.md.

params: 1, 2 = T as param2 * 1 000 000 + param1 ms (two floats keep T exact past float32's
2^24 ms); param1 = -1 ends lockstep. 3 = arrival tolerance m (0 or NaN: none), 4 = largest
horizontal speed m/s, 5, 6 = the point (local north, east, m; the vehicle's GUIDED target), 7 = settle
seconds. COMMAND_ACK: ``result_param2`` = the time_boot_ms reached, ``progress`` = ARRIVED | LAPSED | OFF_TARGET.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocol.mavlink import mavlink

GRANT_CMD = mavlink.MAV_CMD_USER_1
"""31010: grants simulated time."""
HIGH_MS = 1_000_000
"""param2 counts this many milliseconds."""
END = -1.0
"""param1 that ends lockstep (the vehicle runs free)."""
ARRIVED = 1
"""``progress`` bit: the grant ended early, on arrival."""
LAPSED = 2
"""``progress`` bit: the vehicle ran free (not within this client's grants) since the client's last answer."""
OFF_TARGET = 4
"""``progress`` bit: an arrival grant ended after one control step because the point is not the vehicle's
position target (the target was refused, never arrived, or the mode changed)."""


@dataclass(frozen=True)
class Grant:
    """Run until `until_ms`; with a tolerance, stop earlier once settled at (north, east)."""

    until_ms: int
    tolerance: float = 0.0
    max_speed: float = 0.0
    north: float = 0.0
    east: float = 0.0
    settle_s: float = 0.0

    @property
    def early_stop(self) -> bool:
        """True when the grant ends on arrival."""
        return self.tolerance > 0.0

    def params(self) -> tuple[float, float, float, float, float, float, float]:
        """The seven COMMAND_LONG params of this grant."""
        low, high = self.until_ms % HIGH_MS, self.until_ms // HIGH_MS
        if not self.early_stop:
            return float(low), float(high), 0.0, 0.0, 0.0, 0.0, 0.0
        return float(low), float(high), self.tolerance, self.max_speed, self.north, self.east, self.settle_s


def parse_grant(params: tuple[float, ...]) -> Grant | None | str:
    """The grant in a COMMAND_LONG's params 1..7: a Grant, None for "end lockstep", or why it is malformed."""
    p1, p2, tol, vmax, north, east, settle = params
    if p1 == END:
        return None
    if not (math.isfinite(p1) and math.isfinite(p2)) or p1 < 0 or p2 < 0 or p1 >= HIGH_MS \
            or p1 != int(p1) or p2 != int(p2):
        return "Lockstep: param1 must be whole ms 0..999999 (or -1), param2 whole multiples of 1e6 ms"
    until = int(p2) * HIGH_MS + int(p1)
    if math.isnan(tol) or tol == 0.0:
        return Grant(until)
    if not all(math.isfinite(v) for v in (tol, vmax, north, east, settle)) or tol < 0 or vmax <= 0 or settle < 0:
        return "Lockstep: arrival needs tolerance > 0, speed > 0, a finite point and settle >= 0"
    return Grant(until, float(tol), float(vmax), float(north), float(east), float(settle))
