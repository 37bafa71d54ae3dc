"""An injected GPS dropout (`[faults] gps_dropout = [after_s, duration_s]`), sent by the mission's monitor.

The clock is the vehicle's: `after_s` counts simulated seconds from take-off, the first
GLOBAL_POSITION_INT whose relative altitude is above TAKEOFF_ALT_M (sampled at SAMPLE_HZ
simulated, so the dropout starts within 1 / SAMPLE_HZ of the time asked). Then the monitor sets
SIM_GPS_DISABLE = 1 (ArduPilot SITL's parameter) and, `duration_s` later, back to 0. Each set goes
as a burst of BURST copies (a set is idempotent, and on a lossy link one copy of three gets
through far more often than one), again every RESEND_S wall-clock seconds until the vehicle
echoes the new value in PARAM_VALUE, at most ATTEMPTS times. A vehicle without the parameter
says "Param: unknown parameter" (or nothing): that is reported, not hidden.

The times recorded are those of the echoes, so they lag the vehicle's change by the link's
delay: at `--speedup max` a wall-clock millisecond is about 0.1 simulated second, so on a
link with 100 ms latency the dropout starts and ends some 10-30 simulated seconds late. Time a
dropout precisely at a low speedup, or without latency on the monitor's link.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

from protocol.mavlink import VEHICLE_COMPID, VEHICLE_SYSID, mavlink

PARAM = "SIM_GPS_DISABLE"
TAKEOFF_ALT_M = 1.0
SAMPLE_HZ = 2.0
RESEND_S = 1.0
ATTEMPTS = 8
BURST = 3


@dataclass
class DropoutRecord:
    """What happened, for the mission report (simulated seconds since the vehicle booted)."""

    after_s: float
    duration_s: float
    takeoff_s: float | None = None
    off_at_s: float | None = None
    on_at_s: float | None = None
    error: str = ""

    @property
    def done(self) -> bool:
        """Both sets acknowledged."""
        return self.on_at_s is not None and not self.error

    def as_dict(self) -> dict:
        """JSON-ready, with `done`."""
        return {**asdict(self), "done": self.done}


class GpsDropout:
    """The state machine: wait for take-off, switch the GPS off, wait, switch it on; every set acknowledged."""

    def __init__(self, after_s: float, duration_s: float) -> None:
        self.record = DropoutRecord(after_s, duration_s)
        self.sim_s = 0.0
        self._want: float | None = None
        self._sends = 0
        self._last_send = 0.0

    def request_rates(self, mav) -> None:
        """Ask for the samples the take-off and the clock are read from (simulated rate)."""
        mav.command_long_send(VEHICLE_SYSID, VEHICLE_COMPID, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                              mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 1e6 / SAMPLE_HZ, 0, 0, 0, 0, 0)

    def on_message(self, msg) -> None:
        """Feed every message from the vehicle."""
        r, kind = self.record, msg.get_type()
        if kind == "GLOBAL_POSITION_INT":
            self.sim_s = max(self.sim_s, msg.time_boot_ms / 1000.0)
            if r.takeoff_s is None and msg.relative_alt / 1000.0 > TAKEOFF_ALT_M:
                r.takeoff_s = self.sim_s
        elif kind == "PARAM_VALUE" and self._want is not None:
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
            if name.rstrip("\0") == PARAM and msg.param_value == self._want:
                if self._want == 1.0:
                    r.off_at_s = self.sim_s
                else:
                    r.on_at_s = self.sim_s
                self._want = None
        elif kind == "STATUSTEXT" and self._want is not None and PARAM in msg.text and "unknown" in msg.text.lower():
            r.error = f"the vehicle has no parameter {PARAM}: it answered {msg.text!r}"
            self._want = None

    def tick(self, mav) -> None:
        """Send (or resend) the set that is due; call it often."""
        r = self.record
        if r.error or r.on_at_s is not None or r.takeoff_s is None:
            return
        if self._want is None:
            if r.off_at_s is None and self.sim_s >= r.takeoff_s + r.after_s:
                self._start(1.0)
            elif r.off_at_s is not None and self.sim_s >= r.off_at_s + r.duration_s:
                self._start(0.0)
        now = time.monotonic()
        if self._want is not None and now - self._last_send >= RESEND_S:
            if self._sends >= ATTEMPTS:
                r.error = (f"the vehicle did not acknowledge {PARAM} = {self._want:g} after {ATTEMPTS} sends "
                           f"(no PARAM_VALUE: no such parameter, or every answer lost)")
                self._want = None
                return
            self._sends += 1
            self._last_send = now
            for _ in range(BURST):
                mav.param_set_send(VEHICLE_SYSID, VEHICLE_COMPID, PARAM.encode("ascii"), self._want,
                                   mavlink.MAV_PARAM_TYPE_INT8)

    def _start(self, value: float) -> None:
        self._want, self._sends, self._last_send = value, 0, 0.0

    def finish(self) -> DropoutRecord:
        """The record at the end of the mission (says so when the flight ended first)."""
        r = self.record
        if not r.error and not r.done:
            if r.takeoff_s is None:
                r.error = "no take-off seen by the monitor: the dropout never started"
            elif r.off_at_s is None:
                r.error = f"the flight ended before take-off + {r.after_s:g} s: the GPS was never switched off"
            else:
                r.error = f"the flight ended before the GPS was switched back on ({r.duration_s:g} s after it went off)"
        return r
