"""The fault campaign's ground station (no tests here): pymavlink flying `xdrone vehicle --speedup max`.

Written after ArduPilot's autotest (Tools/autotest/vehicle_test_suite.py): a real vehicle process on a
real UDP port, a pymavlink client that sets parameters with PARAM_SET, changes modes, arms, takes
off, and waits for modes, texts and messages. Every wait has a wall-clock timeout; simulated delays
(`delay_sim`) read the vehicle's own clock from the messages' time_boot_ms (and GPS_RAW_INT's
time_usec). That clock lags the vehicle's by up to a few tenths of a simulated second when a text
arrives: texts go ahead of telemetry, which a paced link thins out. The client asks for its
streams with SET_MESSAGE_INTERVAL, so they come in simulated time (a fast HEARTBEAT shows a mode change
within a tenth of a simulated second at any speedup).
"""

from __future__ import annotations

import math
import time
from typing import Callable

from pymavlink import mavutil

from flightsim.geo import GeoOrigin
from mavlink_support import VehicleProcess, client
from protocol.lockstep import END, GRANT_CMD, Grant

M = mavutil.mavlink
MODES = {name: number for number, name in mavutil.mode_mapping_acm.items()}  # ArduCopter name -> custom_mode
STREAMS_HZ = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 10, M.MAVLINK_MSG_ID_SYS_STATUS: 5, M.MAVLINK_MSG_ID_BATTERY_STATUS: 5,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5, M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: 5, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5,
}
POSITION_ONLY = 0x0DF8
MOVE_GRANT_MS = 50
"""Simulated time per lockstep grant while a move is measured (one SIM_STATE at 20 Hz)."""
LOCKSTEP_END = (END, 0, 0, 0, 0, 0, 0)
FENCE_BOX = (0.0, 40.0, 0.0, 40.0, 30.0)
"""The default fence (FENCE_N_MIN, _N_MAX, _E_MIN, _E_MAX, FENCE_ALT_MAX), metres from home."""


def excursion(n: float, e: float, d: float, box: tuple[float, ...] = FENCE_BOX) -> float:
    """How far (m) a point lies outside the fence box or above its ceiling (0 inside)."""
    n_min, n_max, e_min, e_max, ceiling = box
    return max(0.0, n_min - n, n - n_max, e_min - e, e - e_max, -d - ceiling)


class Timeout(AssertionError):
    """A wait ran out of wall-clock time."""


class Autotest:
    """One vehicle process and the GCS that flies it."""

    def __init__(self, *vehicle_args: str, wall_timeout: float = 30.0) -> None:
        self.proc = VehicleProcess(*vehicle_args)
        self.conn = client(self.proc.ports[0])
        self.wall_timeout = wall_timeout
        self.heartbeats = True
        self.texts: list[str] = []
        self.last: dict[str, object] = {}
        self.sim_ms = 0
        self._hb = 0.0
        self.geo: GeoOrigin | None = None
        self.truth: tuple[float, float, float] | None = None
        """The latest TRUE position (SIM_STATE), local NED from home, once `watch_truth` asked for it."""
        self.truth_ms = 0
        self._samples: list[tuple[float, float]] | None = None
        self.traces: list[list[tuple[float, float]]] = []
        """Per move flown by `move`: (simulated seconds since the target went in, true horizontal error m) per grant."""
        self._last_grant_ms = 0
        self.max_excursion = 0.0
        """The largest true distance outside the fence box seen in SIM_STATE, m."""
        for msg_id, hz in STREAMS_HZ.items():
            self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    # ------------------------------------------------------------------ receiving
    def _pump(self, block_s: float = 0.05):
        """Receive one message (or nothing within block_s); keeps heartbeats going unless stopped."""
        now = time.monotonic()
        if self.heartbeats and now - self._hb > 0.25:
            self._hb = now
            self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        msg = self.conn.recv_match(blocking=True, timeout=block_s)
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        kind = msg.get_type()
        self.last[kind] = msg
        t = getattr(msg, "time_boot_ms", None)
        if t is None and kind in ("GPS_RAW_INT",):
            t = msg.time_usec // 1000  # the vehicle's boot time too
        if t is not None:
            self.sim_ms = max(self.sim_ms, t)
        if kind == "STATUSTEXT":
            self.texts.append(msg.text)
        elif kind == "SIM_STATE" and self.geo is not None:
            self.truth = n, e, d = self.geo.to_ned(msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt)
            self.truth_ms = self.sim_ms
            if self._samples is not None:
                self._samples.append((n, e))
            self.max_excursion = max(self.max_excursion, excursion(n, e, d))
        return msg

    def watch_truth(self, hz: float = 20.0) -> None:
        """Stream SIM_STATE (the simulation's truth) and track the true fence excursion from now on."""
        ack = self.command(M.MAV_CMD_GET_HOME_POSITION)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        home = self.wait_message("HOME_POSITION")
        self.geo = GeoOrigin(home.latitude * 1e-7, home.longitude * 1e-7, home.altitude * 1e-3)
        self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SIM_STATE, 1e6 / hz)
        self.wait(lambda: self.truth is not None, "SIM_STATE")

    def wait(self, done: Callable[[], object], what: str, timeout: float | None = None):
        """Receive until done() is truthy (returns it); Timeout after `timeout` wall seconds."""
        end = time.monotonic() + (timeout or self.wall_timeout)
        while time.monotonic() < end:
            got = done()
            if got:
                return got
            self._pump()
        raise Timeout(f"timed out waiting for {what}; last texts: {self.texts[-6:]}")

    def wait_message(self, kind: str, cond: Callable[[object], bool] = lambda m: True,
                     timeout: float | None = None):
        """The next `kind` message satisfying cond."""
        end = time.monotonic() + (timeout or self.wall_timeout)
        while time.monotonic() < end:
            msg = self._pump()
            if msg is not None and msg.get_type() == kind and cond(msg):
                return msg
        raise Timeout(f"timed out waiting for {kind}; last texts: {self.texts[-6:]}")

    def wait_text(self, fragment: str, timeout: float | None = None, since: int = 0) -> str:
        """The first STATUSTEXT (from index `since`) containing `fragment`."""
        def found():
            return next((t for t in self.texts[since:] if fragment in t), None)
        return self.wait(found, f"the text {fragment!r}", timeout)

    def delay_sim(self, seconds: float) -> None:
        """Let `seconds` of simulated time pass (read off the vehicle's messages)."""
        self.wait_message("HEARTBEAT")
        end = self.sim_ms + seconds * 1000.0
        self.wait(lambda: self.sim_ms >= end, f"{seconds} simulated seconds")

    # ------------------------------------------------------------------ state
    @property
    def mode(self) -> int | None:
        """The latest HEARTBEAT's custom_mode."""
        hb = self.last.get("HEARTBEAT")
        return None if hb is None else hb.custom_mode

    @property
    def armed(self) -> bool:
        """The latest HEARTBEAT's armed flag."""
        hb = self.last.get("HEARTBEAT")
        return bool(hb and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    def wait_mode(self, name: str, timeout: float | None = None) -> None:
        """Until the vehicle reports mode `name`."""
        want = MODES[name]
        self.wait_message("HEARTBEAT", lambda m: m.custom_mode == want, timeout)

    def wait_disarmed(self, timeout: float | None = None) -> None:
        """Until a HEARTBEAT says disarmed."""
        self.wait_message("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout)

    def position(self) -> tuple[float, float, float]:
        """The latest LOCAL_POSITION_NED (the vehicle's estimate)."""
        p = self.wait_message("LOCAL_POSITION_NED")
        return p.x, p.y, p.z

    # ------------------------------------------------------------------ commands
    def command(self, cmd: int, *params: float, timeout: float = 10.0):
        """COMMAND_LONG; returns its COMMAND_ACK (resent every wall second until answered)."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
            try:
                return self.wait_message("COMMAND_ACK", lambda m: m.command == cmd, timeout=1.0)
            except Timeout:
                continue
        raise Timeout(f"no COMMAND_ACK for command {cmd}")

    def set_param(self, name: str, value: float, timeout: float = 10.0) -> None:
        """PARAM_SET, until its PARAM_VALUE echo carries the value."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.conn.mav.param_set_send(1, 1, name.encode(), float(value), M.MAV_PARAM_TYPE_REAL32)
            try:
                self.wait_message("PARAM_VALUE", lambda m: m.param_id == name and math.isclose(
                    m.param_value, value, rel_tol=1e-6, abs_tol=1e-6), timeout=1.0)
                return
            except Timeout:
                continue
        raise Timeout(f"{name} was not set to {value}")

    def change_mode(self, name: str) -> None:
        """DO_SET_MODE, accepted, and reported."""
        ack = self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODES[name])
        assert ack.result == M.MAV_RESULT_ACCEPTED, (name, ack.result, self.texts[-3:])
        self.wait_mode(name)

    def wait_ready_to_arm(self) -> None:
        """Until EKF_STATUS_REPORT says a position is predicted (what arming needs)."""
        self.wait_message("EKF_STATUS_REPORT", lambda m: m.flags & M.EKF_PRED_POS_HORIZ_ABS)

    def takeoff(self, alt: float = 5.0, mode: str = "GUIDED") -> None:
        """Mode, arm, NAV_TAKEOFF, and wait at the altitude."""
        self.wait_ready_to_arm()
        self.change_mode(mode)
        ack = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED, self.texts[-3:]
        ack = self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt)
        assert ack.result == M.MAV_RESULT_ACCEPTED, self.texts[-3:]
        self.wait_message("LOCAL_POSITION_NED", lambda m: -m.z > alt - 0.15)

    def goto(self, north: float, east: float, down: float, tolerance: float = 0.2) -> None:
        """A LOCAL_NED position target, and wait until the estimate is within `tolerance` of it."""
        self.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY,
                                                         north, east, down, 0, 0, 0, 0, 0, 0, 0, 0)
        self.wait_message("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (north, east, down)) < tolerance)

    def send_target(self, north: float, east: float, down: float) -> None:
        """One LOCAL_NED position target, not waited for."""
        self.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY,
                                                         north, east, down, 0, 0, 0, 0, 0, 0, 0, 0)

    def move(self, origin: tuple[float, float, float], target: tuple[float, float, float], window_s: float = 4.0,
             tolerance: float = 0.1) -> tuple[float, float, float]:
        """A move from `origin` (the last target) to `target`, measured on the TRUE position over `window_s`.

        Returns (settle time: the last simulated time the error exceeded `tolerance`, or window_s if it
        never settled; overshoot past the target along the move; the error at the end), as
        flight_support.fly_move measures in-process. Needs `watch_truth`.

        The move runs in lockstep (the pilot's MAV_CMD_USER_1 grants, MOVE_GRANT_MS at a time): the target
        goes in while the clock is held, so the window starts at the instant the vehicle has it. Free-running
        at --speedup max, a few wall milliseconds of this client's latency are tenths of a simulated second,
        more the faster the vehicle runs, and the settle times measured the client as much as the vehicle.
        The vehicle runs free again afterwards.
        """
        # hold the clock here: a grant to an instant already reached (later than every earlier grant, which the
        # vehicle would take for a stale copy of one it has answered)
        t0 = self.hold()
        self.send_target(*target)
        axis = (target[0] - origin[0], target[1] - origin[1])
        length = math.hypot(*axis) or 1.0
        settle, over, err = 0.0, 0.0, float("inf")
        t, end_ms = t0, t0 + int(round(window_s * 1000.0))
        trace: list[tuple[float, float]] = []
        self.traces.append(trace)
        try:
            while t < end_ms:
                self._samples = []
                t = self._grant(min(t + MOVE_GRANT_MS, end_ms))
                for n, e in self._samples:  # SIM_STATE streamed within this grant: at most MOVE_GRANT_MS old
                    err = math.hypot(target[0] - n, target[1] - e)
                    if err > tolerance:
                        settle = (t - t0) / 1000.0
                    over = max(over, ((n - origin[0]) * axis[0] + (e - origin[1]) * axis[1]) / length - length)
                if self._samples:
                    trace.append(((t - t0) / 1000.0, err))
        finally:
            self._samples = None
            self.release()
        return (window_s if err > tolerance else min(settle, window_s)), over, err

    def hold(self) -> int:
        """Hold the vehicle's clock at the instant it has reached (until `release`); returns that instant.

        What a test sets while the clock is held takes effect at a known simulated instant, not a few
        wall milliseconds (tenths of a simulated second at --speedup max) after it was asked for.
        """
        return self._grant(max(self.sim_ms, self._last_grant_ms + 1))

    def release(self) -> None:
        """Let the vehicle's clock run free again."""
        self.conn.mav.command_long_send(1, 1, GRANT_CMD, 0, *LOCKSTEP_END)

    def _grant(self, until_ms: int) -> int:
        """Run the vehicle to time_boot_ms `until_ms` and hold it there (at once if reached); returns the time reached."""
        self._last_grant_ms = until_ms
        params = Grant(until_ms).params()
        end = time.monotonic() + self.wall_timeout
        resend = 0.0
        while time.monotonic() < end:
            if time.monotonic() >= resend:
                self.conn.mav.command_long_send(1, 1, GRANT_CMD, 0, *params)
                resend = time.monotonic() + 1.0  # a lost grant or answer is resent (grants are idempotent)
            msg = self._pump(0.02)
            if (msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == GRANT_CMD
                    and msg.result == M.MAV_RESULT_ACCEPTED and msg.result_param2 >= until_ms):
                self.sim_ms = max(self.sim_ms, msg.result_param2)
                return msg.result_param2
        raise Timeout(f"no answer to the lockstep grant to {until_ms} ms; last texts: {self.texts[-6:]}")

    def close(self) -> None:
        """Close the client and end the vehicle by its handle."""
        try:
            self.conn.close()
        finally:
            self.proc.stop()
