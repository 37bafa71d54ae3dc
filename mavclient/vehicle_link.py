"""The pilot's MAVLink client: talks to any ArduCopter-compatible vehicle through pymavlink.

It does what a companion computer does: heartbeats as a GCS, GUIDED, arm, takeoff, 1 m
position targets in LOCAL_NED, and waits for arrival on the vehicle's own (simulation) clock,
read from the time_boot_ms of its telemetry. Waiting for a silent peer is bounded by
wall-clock time instead (design.md: "Two clocks").

With ``lockstep`` (the default) it holds the vehicle's clock (mavclient/lockstep_client.py): the
vehicle runs only within the pilot's grants, so a seeded flight repeats exactly; a vehicle
that cannot (real ArduPilot) is flown free-running, and the pilot says so once.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

from mavclient.heartbeats import Heartbeats
from mavclient.errors import LinkError
from mavclient.lockstep_client import QUIET_STREAMS, LockstepClient, set_intervals
from mavclient.prearm import wait_armable
from mavclient.write_behind import WriteBehind
from mavclient.takeover import COPTER_MODES, takeover
from protocol.mavlink import PILOT_COMPID, PILOT_SYSID, VEHICLE_COMPID, VEHICLE_SYSID, mavlink
from protocol.mavlink import connect as open_connection
from protocol.signing import apply_signing


POSITION_ONLY = 0x0DF8


@dataclass
class ArrivalSettings:
    """When a move counts as flown (simulation seconds and metres)."""

    tolerance_m: float = 0.1
    settle_s: float = 0.3
    max_speed_ms: float = 0.2
    timeout_s: float = 15.0
    accept_timeout_s: float = 15.0
    """Wall-clock seconds to wait for the vehicle to take or refuse a new target (a protocol
    answer, not flight: at high speedups telemetry is capped in wall-clock time)."""
    resend_s: float = 1.0
    """Wall-clock seconds after which an unanswered target is sent again (it is absolute, so a
    resend cannot fly the move twice)."""


ACK_TIMEOUT_S = 1.5
"""Wall-clock seconds to wait for one COMMAND_ACK before resending: a protocol answer, so wall
time (at --speedup max three simulated seconds pass in milliseconds)."""
COMMAND_ATTEMPTS = 12
"""Sends of one command before giving up (a lossy link loses the command or its answer). At 30 %
loss each way a round trip fails 51 % of the time: 5 sends lost a mission's command in 4 of 20
(bench/faults_links.py); 12 fail once in 3 000 commands (20/20 missions at 20 % and at 30 %)."""


@dataclass
class VehicleState:
    """What the pilot knows about the vehicle, from its telemetry."""

    time_s: float = 0.0
    north: float = math.nan
    east: float = math.nan
    down: float = math.nan
    vn: float = 0.0
    ve: float = 0.0
    range_m: float = math.nan
    finds: int = 0
    range_time_s: float = -1.0
    mode: int = -1
    armed: bool = False
    target: tuple[float, float, float] | None = None
    target_time_s: float = -1.0
    target_count: int = 0
    """POSITION_TARGET_LOCAL_NED messages received (lockstep holds the time: a new echo has the old stamp)."""
    pos_ms: int = -1
    """time_boot_ms of the newest LOCAL_POSITION_NED (an older one, reordered on the way, is ignored)."""
    range_ms: int = -1
    """time_boot_ms of the newest DISTANCE_SENSOR."""
    texts: list[tuple[float, int, str]] = field(default_factory=list)
    battery_consumed_mah: float = math.nan
    """BATTERY_STATUS current_consumed (NaN until one came, or when the vehicle does not know it)."""
    battery_remaining_pct: float = math.nan
    battery_voltage_v: float = math.nan


class VehicleLink:
    """A MAVLink connection to one vehicle, with the few high-level operations the pilot needs."""

    def __init__(self, connect: str, wall_timeout_s: float = 30.0, sysid: int = PILOT_SYSID,
                 compid: int = PILOT_COMPID, lockstep: bool = True,
                 notice: Callable[[str], None] | None = None, signing_key: bytes | None = None) -> None:
        try:
            self.mav = open_connection(connect, sysid, compid, autoreconnect=False)
        except Exception as exc:  # pymavlink raises socket errors, ValueError, ...
            raise LinkError(f"cannot open MAVLink connection {connect!r}: {exc}") from None
        # MAVLink 2 signing (protocol/signing.py): sign everything, accept only what is signed with the key
        apply_signing(self.mav, signing_key)
        self.outgoing = WriteBehind(self.mav)  # on while the pilot holds the clock (mavclient/write_behind.py)
        self._beats = Heartbeats(self.mav)
        self._beats.start()
        self.connect = connect
        self.wall_timeout_s = wall_timeout_s
        self.state = VehicleState()
        self.target_system = VEHICLE_SYSID
        self.target_component = VEHICLE_COMPID
        self._find_base = 0
        self._find_raw = None
        self.listeners: list = []  # called with every message of the vehicle's system
        self.peer_listeners: list = []  # called with every message, of any system (a ground station's answers)
        self.last_resent = False
        """Whether the last command() needed more than one send (so an earlier one may have worked)."""
        self.notice = notice or (lambda text: print(f"pilot: {text}", file=sys.stderr, flush=True))
        self.lockstep_wanted = lockstep
        self.lockstep = LockstepClient(self, self.notice)

    # -- receiving -----------------------------------------------------------------------------
    def pump(self, wall_timeout: float = 0.05):
        """Receive one message (or time out) and keep the state current (our heartbeat has its own thread)."""
        self.outgoing.flush()  # what was sent since the last read, in one datagram
        msg = self.mav.recv_match(blocking=True, timeout=wall_timeout)
        if msg is None:
            return None
        if msg.get_srcSystem() != self.target_system:
            # A station of another system (`xdrone station` is 252 by default) acknowledges decisions too.
            for fn in self.peer_listeners:
                fn(msg)
            return msg
        t = msg.get_type()
        s = self.state
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None:
            s.time_s = max(s.time_s, boot_ms / 1000.0)
        if t == "LOCAL_POSITION_NED":
            if boot_ms < s.pos_ms:
                return msg  # older than what we have (a reordering link)
            s.pos_ms = boot_ms
            s.north, s.east, s.down, s.vn, s.ve = msg.x, msg.y, msg.z, msg.vx, msg.vy
        elif t == "DISTANCE_SENSOR":
            if boot_ms < s.range_ms:
                return msg
            s.range_ms = boot_ms
            s.range_m = msg.current_distance / 100.0
            raw = int(msg.id)
            if self._find_raw is not None and raw < self._find_raw:
                self._find_base += 256  # the id wraps modulo 256 (docs/interfaces.md)
            self._find_raw = raw
            s.finds = self._find_base + raw
            s.range_time_s = s.time_s
        elif t == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            s.mode = int(msg.custom_mode)
            s.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        elif t == "POSITION_TARGET_LOCAL_NED":
            s.target = (msg.x, msg.y, msg.z)
            s.target_time_s = s.time_s
            s.target_count += 1
        elif t == "STATUSTEXT" and msg.get_srcComponent() == self.target_component:
            # The station speaks as another component of system 1: its explanations are not the vehicle's reasons.
            s.texts.append((s.time_s, int(msg.severity), msg.text))
            del s.texts[:-50]
        elif t == "BATTERY_STATUS":
            s.battery_consumed_mah = float(msg.current_consumed) if msg.current_consumed >= 0 else math.nan
            s.battery_remaining_pct = float(msg.battery_remaining) if msg.battery_remaining >= 0 else math.nan
            s.battery_voltage_v = msg.voltages[0] / 1000.0 if msg.voltages[0] != 65535 else math.nan
        for fn in self.listeners:
            fn(msg)
        for fn in self.peer_listeners:
            fn(msg)
        return msg

    def wait(self, predicate, sim_timeout: float | None = None, what: str = "the vehicle",
             wall_timeout: float | None = None) -> None:
        """Pump until `predicate()` is true.

        `sim_timeout` bounds what measures flight (simulated seconds); `wall_timeout` bounds a wait
        for the other process to answer (wall-clock seconds). A vehicle silent for the link's
        wall timeout is given up on in any case.
        """
        start_sim, start_wall = self.state.time_s, time.monotonic()
        last_msg = time.monotonic()
        while not predicate():
            if self.pump() is not None:
                last_msg = time.monotonic()
            now = time.monotonic()
            if sim_timeout is not None and self.state.time_s - start_sim > sim_timeout:
                raise LinkError(f"timed out after {sim_timeout:g} s (simulated) waiting for {what}")
            if wall_timeout is not None and now - start_wall > wall_timeout:
                raise LinkError(f"the vehicle did not answer within {wall_timeout:g} s waiting for {what}")
            if now - last_msg > self.wall_timeout_s:
                raise LinkError(f"no message from the vehicle at {self.connect} for {self.wall_timeout_s:g} s "
                                f"while waiting for {what}")
            if sim_timeout is None and wall_timeout is None and now - start_wall > 10 * self.wall_timeout_s:
                raise LinkError(f"gave up waiting for {what}")

    def wait_heartbeat(self) -> None:
        """Wait for the vehicle's heartbeat and take its system and component id."""
        deadline = time.monotonic() + self.wall_timeout_s
        while time.monotonic() < deadline:
            msg = self.mav.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if msg is not None and msg.type != mavlink.MAV_TYPE_GCS \
                    and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                self.target_system, self.target_component = msg.get_srcSystem(), msg.get_srcComponent()
                self.state.mode = int(msg.custom_mode)
                if not (self.lockstep_wanted and self.lockstep.start()):
                    self.request_rates()  # held, the grants' snapshots replace the streams (lockstep_client.py)
                self.advance_until(lambda: not math.isnan(self.state.north) and self.state.range_time_s >= 0,
                                   sim_timeout=None, what="position and mailbox range telemetry")
                return
        raise LinkError(f"no vehicle heartbeat on {self.connect} within {self.wall_timeout_s:g} s")

    @property
    def in_lockstep(self) -> bool:
        """True while the pilot holds the vehicle's clock."""
        return self.lockstep.active

    def advance_until(self, predicate, sim_timeout: float | None, what: str, step_s: float = 0.1) -> None:
        """Let simulated time pass until `predicate()` (in lockstep: grants of `step_s`, checked on each snapshot).

        `sim_timeout` None: free-running, only the wall-clock limits apply; in lockstep, 60 simulated seconds.
        """
        if not self.in_lockstep:
            self.wait(predicate, sim_timeout=sim_timeout, what=what)
            return
        limit = 60.0 if sim_timeout is None else sim_timeout
        start = self.lockstep.clock_ms
        while not predicate():
            if self.lockstep.clock_ms - start > limit * 1000.0:
                raise LinkError(f"timed out after {limit:g} s (simulated) waiting for {what}")
            self.lockstep.advance(step_s)

    def sync_until(self, predicate, wall_timeout: float, what: str) -> None:
        """Wait for a state a command set at once (mode, armed): in lockstep, fresh snapshots without advancing time."""
        if not self.in_lockstep:
            self.wait(predicate, wall_timeout=wall_timeout, what=what)
            return
        deadline = time.monotonic() + wall_timeout
        while True:
            self.lockstep.sync()
            if predicate():
                return
            if time.monotonic() > deadline:
                raise LinkError(f"the vehicle did not answer within {wall_timeout:g} s waiting for {what}")

    PILOT_RATES_HZ = {"LOCAL_POSITION_NED": 20.0, "DISTANCE_SENSOR": 20.0, "POSITION_TARGET_LOCAL_NED": 10.0,
                      "BATTERY_STATUS": 1.0}

    def request_rates(self) -> None:
        """Ask for the telemetry the pilot flies by at useful simulated rates (SET_MESSAGE_INTERVAL).

        Sent without waiting for the acknowledgements: a vehicle that ignores them still streams
        its defaults, which are enough. The other streams are set to their defaults, in case an earlier
        pilot held the clock on this link and ended without giving it back (its streams off).
        """
        set_intervals(self, [name for name in QUIET_STREAMS if name not in self.PILOT_RATES_HZ], 0)
        for name, hz in self.PILOT_RATES_HZ.items():
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            self.mav.mav.command_long_send(self.target_system, self.target_component,
                                           mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz,
                                           0, 0, 0, 0, 0)

    # -- commands ------------------------------------------------------------------------------
    def command(self, cmd: int, *params: float, ack_timeout: float = ACK_TIMEOUT_S) -> int:
        """COMMAND_LONG and its COMMAND_ACK result, resent on silence like a GCS (wall-clock waits)."""
        p = list(params) + [0.0] * (7 - len(params))
        result: list[int] = []

        def on_ack(msg) -> None:
            if msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
                result.append(int(msg.result))

        self.listeners.append(on_ack)
        try:
            for attempt in range(COMMAND_ATTEMPTS):
                self.last_resent = attempt > 0
                confirmation = min(attempt, 255)
                self.mav.mav.command_long_send(self.target_system, self.target_component, cmd, confirmation, *p)
                try:
                    self.wait(lambda: bool(result), wall_timeout=ack_timeout, what=f"COMMAND_ACK of command {cmd}")
                    return result[0]
                except LinkError:
                    if attempt == COMMAND_ATTEMPTS - 1:
                        raise
        finally:
            self.listeners.remove(on_ack)
        return -1

    def set_mode(self, name: str) -> None:
        """Switch flight mode and wait until the heartbeat shows it."""
        mode = COPTER_MODES[name]
        res = self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        if res != mavlink.MAV_RESULT_ACCEPTED:
            raise LinkError(f"vehicle refused mode {name}: {self.last_text()}")
        self.sync_until(lambda: self.state.mode == mode, wall_timeout=5.0, what=f"mode {name}")

    def arm(self, sim_timeout: float = 30.0) -> None:
        """Arm once the vehicle reports itself armable (mavclient/prearm.py); a refusal is retried until `sim_timeout`."""
        wait_armable(self, sim_timeout)
        start = self.state.time_s
        while True:
            res = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if res == mavlink.MAV_RESULT_ACCEPTED:
                self.sync_until(lambda: self.state.armed, wall_timeout=5.0, what="the armed flag")
                return
            if self.state.time_s - start > sim_timeout:
                raise LinkError(f"vehicle would not arm: {self.last_text()}")
            t0 = self.state.time_s
            self.advance_until(lambda: self.state.time_s - t0 >= 0.5, sim_timeout=5.0,
                               what="time to pass before re-arming", step_s=0.5)

    def takeoff(self, altitude_m: float) -> None:
        """Take off in GUIDED and wait until the search height is reached."""
        for attempt in range(3):
            n_texts = len(self.state.texts)
            res = self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, altitude_m)
            if res != mavlink.MAV_RESULT_ACCEPTED and self.last_resent and self.in_lockstep:
                self.lockstep.sync()  # the state of this instant, for _took_off
            if res == mavlink.MAV_RESULT_ACCEPTED or (self.last_resent and self._took_off(n_texts)):
                break
            if attempt < 2 and not self.state.armed:
                # Disarmed itself (idle on the ground) while the command was lost on the way: arm again.
                self.arm()
                continue
            raise LinkError(f"vehicle refused takeoff: {self.last_text()}")
        self.advance_until(lambda: -self.state.down >= 0.95 * altitude_m, sim_timeout=30.0,
                           what=f"takeoff to {altitude_m:g} m", step_s=0.5)

    def _took_off(self, n_texts: int) -> bool:
        """After a resent NAV_TAKEOFF: did an earlier send (its ACK lost) start the climb?"""
        s = self.state
        said = any("already flying" in text.lower() for _, _, text in s.texts[n_texts:])
        # The answer's STATUSTEXT may be lost too: an armed vehicle off the ground in GUIDED says the same.
        airborne = s.armed and s.mode == COPTER_MODES["GUIDED"] and -s.down > 0.3
        return said or airborne

    def land(self) -> None:
        """Switch to LAND and wait for the automatic disarm."""
        self.set_mode("LAND")
        self.advance_until(lambda: not self.state.armed, sim_timeout=60.0, what="landing and disarm", step_s=1.0)

    def goto(self, north: float, east: float, down: float, arrival: ArrivalSettings) -> tuple[bool, str]:
        """Fly to a LOCAL_NED point; returns (accepted, reason) once settled or refused.

        The vehicle either echoes the new target in POSITION_TARGET_LOCAL_NED or refuses it with
        a "Fence: ..." STATUSTEXT (docs/interfaces.md); only then is arrival awaited.
        """
        s = self.state
        self.check_guided()
        n_texts = len(s.texts)
        sent_at = s.time_s

        def send() -> None:
            self.mav.mav.set_position_target_local_ned_send(
                int(s.time_s * 1000) & 0xFFFFFFFF, self.target_system, self.target_component,
                mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, north, east, down, 0, 0, 0, 0, 0, 0, 0, 0)

        verdict: list[str] = []
        if self.in_lockstep:
            return self._goto_lockstep(send, north, east, n_texts, arrival)

        def decided() -> bool:
            self.check_guided()
            for _, _, text in s.texts[n_texts:]:
                if text.startswith("Fence"):
                    verdict.append(text)
                    return True
            tgt = s.target
            if tgt is not None and s.target_time_s > sent_at and math.hypot(tgt[0] - north, tgt[1] - east) < 1e-3:
                verdict.append("")
                return True
            return False

        deadline = time.monotonic() + arrival.accept_timeout_s
        while True:  # a lost target (or its echo) is sent again until the vehicle takes or refuses it
            send()
            left = deadline - time.monotonic()
            try:
                self.wait(decided, wall_timeout=min(arrival.resend_s, max(left, 0.0)),
                          what="the vehicle to take or refuse the target")
                break
            except LinkError:
                if time.monotonic() >= deadline:
                    raise LinkError(f"the vehicle did not take or refuse the target ({north:.1f}, {east:.1f}) "
                                    f"within {arrival.accept_timeout_s:g} s") from None
        if verdict[0]:
            return False, verdict[0]
        settled_since: list[float] = []

        def settled() -> bool:
            self.check_guided()  # a failsafe mid-move: the vehicle will not arrive
            close = math.hypot(s.north - north, s.east - east) <= arrival.tolerance_m \
                and math.hypot(s.vn, s.ve) <= arrival.max_speed_ms
            if not close:
                settled_since.clear()
                return False
            if not settled_since:
                settled_since.append(s.time_s)
            return s.time_s - settled_since[0] >= arrival.settle_s

        self.wait(settled, sim_timeout=arrival.timeout_s, what=f"arrival at ({north:.1f}, {east:.1f})")
        # A range sample taken after arrival, so the observation sees the settled position.
        t_arrived = s.time_s
        self.wait(lambda: s.range_time_s > t_arrived, wall_timeout=5.0, what="a mailbox range reading")
        return True, ""

    def _goto_lockstep(self, send, north: float, east: float, n_texts: int,
                       arrival: ArrivalSettings) -> tuple[bool, str]:
        """goto() holding the clock: the target, then one grant that flies the move (resent if the target was lost)."""
        s = self.state
        deadline = time.monotonic() + arrival.accept_timeout_s
        while True:
            send()  # applied before the grant that follows it: at the same simulated instant in every run
            outcome = self.lockstep.fly_to(north, east, arrival.tolerance_m, arrival.max_speed_ms, arrival.settle_s,
                                           arrival.timeout_s)
            if outcome == "arrived":
                return True, ""  # the grant's snapshot is the settled instant: position and range of it
            self.check_guided()
            refusal = next((text for _, _, text in s.texts[n_texts:] if text.startswith("Fence")), None)
            if refusal is not None:
                return False, refusal
            if outcome == "timeout":
                raise LinkError(f"timed out after {arrival.timeout_s:g} s (simulated) waiting for arrival at "
                                f"({north:.1f}, {east:.1f})")
            if time.monotonic() >= deadline:
                raise LinkError(f"the vehicle did not take or refuse the target ({north:.1f}, {east:.1f}) "
                                f"within {arrival.accept_timeout_s:g} s: {self.last_text()}")

    def check_guided(self) -> None:
        """ModeTakenOver when the vehicle left GUIDED on its own or by another's command (mavclient/takeover.py)."""
        taken = takeover(self)
        if taken is not None:
            raise taken

    def last_text(self) -> str:
        """The vehicle's latest STATUSTEXT (the reason of a refusal)."""
        return self.state.texts[-1][2] if self.state.texts else "no reason given"

    def close(self) -> None:
        """Give the vehicle's clock back and close the connection."""
        self._beats.stop()
        try:
            self.lockstep.end()
        except Exception:  # closing must not fail on a dead link
            pass
        try:
            self.mav.close()
        except Exception:
            pass
