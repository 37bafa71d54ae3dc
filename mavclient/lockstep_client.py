"""The pilot's side of lockstep with the agent: it grants the vehicle simulated time, a step at a time.

While the pilot holds the clock the vehicle runs only within its grants (protocol/lockstep.py,
docs/interfaces.md), so every command the pilot sends between two grants reaches the physics
at the same simulated instant in every run, and what the pilot observes is the snapshot the
vehicle sends at the end of each grant (LOCAL_POSITION_NED and DISTANCE_SENSOR stamped with
the instant reached), never a sample that depends on wall-clock timing.

Round trips are kept few for slow and lossy links: a move is one grant that ends on arrival
(the settle check runs on the vehicle, in simulated time); waits for a state (mode, armed) ask
for a snapshot without advancing time; only the climb and the landing advance in fixed steps.
A lost grant or answer is sent again (the vehicle answers a repeated grant, never runs it twice).
Held, the pilot needs no telemetry streams (each grant's snapshot has position, range, mode, target and
battery), so it turns its link's streams off (`QUIET_STREAMS`) and back to their defaults when it gives the
clock back: every streamed datagram woke the pilot during a move, and at --speedup max the vehicle's
sends to a waking process cost it as much wall time as its physics. The other way, what the pilot sends
between two reads goes out in one datagram while it holds the clock (mavclient/write_behind.py).

A vehicle that answers the first grant with anything but ACCEPTED (real ArduPilot: UNSUPPORTED),
or not at all, is flown free-running, as before, and the pilot says so once.
"""

from __future__ import annotations

import time
from typing import Callable

from mavclient.errors import LinkError
from protocol.lockstep import ARRIVED, END, GRANT_CMD, LAPSED, OFF_TARGET, Grant
from protocol.mavlink import mavlink

RESEND_S = 0.5
"""Wall-clock seconds after which a grant the vehicle has acknowledged as in progress is sent again
(its final answer may have been lost), and the longest wait before resending any grant."""
MIN_RESEND_S = 0.05
"""A grant without any answer is sent again after 3 round trips (measured on answers that came at once), at least this."""
SNAPSHOT_GRACE_S = 0.1
"""After an answer that came before its snapshot (a reordering link): wait this long, then ask again."""
GIVE_UP_S = 7.5
"""Wall-clock seconds without any answer to a grant (not even IN_PROGRESS) before giving up."""
QUIET_STREAMS = ("HEARTBEAT", "SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE",
                 "VFR_HUD", "HOME_POSITION", "EXTENDED_SYS_STATE", "BATTERY_STATUS", "SYSTEM_TIME", "MISSION_CURRENT",
                 "POSITION_TARGET_LOCAL_NED", "DISTANCE_SENSOR", "EKF_STATUS_REPORT")
"""The telemetry an ArduCopter-like vehicle streams by default: off on the pilot's link while it holds the clock
(rates are per link; a ground station on a link of its own keeps its streams)."""


def set_intervals(link, names, interval_us: float) -> None:
    """SET_MESSAGE_INTERVAL for each message named, without waiting for the answers (-1 off, 0 the default)."""
    for name in names:
        msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        link.mav.mav.command_long_send(link.target_system, link.target_component, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                       0, msg_id, interval_us, 0, 0, 0, 0, 0)


class LockstepClient:
    """Grants simulated time over one VehicleLink (duck-typed: mav, pump(), state, listeners, target ids)."""

    def __init__(self, link, notice: Callable[[str], None]) -> None:
        self.link = link
        self.notice = notice
        self.active = False
        """True once the vehicle accepted the first grant (and until the flight ends)."""
        self.clock_ms = 0
        """The vehicle's time_boot_ms at the end of the last grant."""
        self.lapses = 0
        """Answers that said the vehicle had run free since the previous one (the first grant's excepted)."""
        self.held_from_boot = False
        """True when the vehicle had not run free before the first grant (a repeatable flight)."""
        self.grants = 0
        self.resends = 0
        self.rtt_s: float | None = None
        """Smoothed round trip of grants answered at once (no simulated time to run)."""
        self.longest_hold_s = 0.0
        """The longest wall-clock time the pilot kept the vehicle held (from an answer to the next grant):
        the margin to the vehicle's silence timeout."""
        self.during_move: Callable[[], None] | None = None
        """Work to do once while the vehicle flies the next move's grant (the pilot's estimate of the decision it
        flies): run right after the grant is sent, so the pilot computes while the vehicle simulates."""
        self.work_s = 0.0
        """Wall-clock seconds spent on `during_move` work inside move grants."""
        self._answered_at: float | None = None

    @property
    def repeatable(self) -> bool:
        """True while every simulated instant of the flight so far ran within this pilot's grants."""
        return self.active and self.held_from_boot and self.lapses == 0

    def start(self) -> bool:
        """Take the vehicle's clock (a grant of nothing); False, said once, when the vehicle cannot lockstep."""
        try:
            ack = self._grant(Grant(0), first=True)
        except LinkError as exc:
            self.notice(f"lockstep: {exc}; flying free-running (the flight will not repeat exactly)")
            return False
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            name = mavlink.enums["MAV_RESULT"].get(ack.result)
            self.notice(f"lockstep: the vehicle answered MAV_CMD_USER_1 with {name.name if name else ack.result}; "
                        "flying free-running (the flight will not repeat exactly)")
            return False
        self.active = True
        set_intervals(self.link, QUIET_STREAMS, -1)  # a lost one only leaves a stream on
        if hasattr(self.link, "outgoing"):
            self.link.outgoing.on = True  # a decision's messages, its target and its grant: one datagram
        self.held_from_boot = not ack.progress & LAPSED
        if not self.held_from_boot:
            self.notice(f"lockstep from t = {ack.result_param2 / 1000:.1f} s: the vehicle ran free before (start it "
                        "with `xdrone vehicle --lockstep` for a flight that repeats exactly)")
        return True

    def sync(self) -> None:
        """A fresh snapshot of the current instant, without advancing time."""
        self._grant(Grant(self.clock_ms))

    def advance(self, seconds: float) -> None:
        """Let `seconds` of simulated time pass (to the next whole millisecond)."""
        self._grant(Grant(self.clock_ms + max(1, int(round(seconds * 1000.0)))))

    def fly_to(self, north: float, east: float, tolerance: float, max_speed: float, settle_s: float,
               timeout_s: float) -> str:
        """One grant for a move to the vehicle's GUIDED target (north, east), sent just before.

        Returns "arrived" once settled there, "off target" after one control step when the vehicle's
        target is not that point (refused or lost), "timeout" when `timeout_s` passed first.
        """
        start = self.clock_ms
        grant = Grant(start + int(round(timeout_s * 1000.0)), tolerance, max_speed, north, east, settle_s)
        work, self.during_move = self.during_move, None
        ack = self._grant(grant, after_ms=start, work=work)
        if ack.progress & ARRIVED:
            return "arrived"
        return "off target" if ack.progress & OFF_TARGET else "timeout"

    def end(self) -> None:
        """Give the clock back (the vehicle runs free); best effort, no answer awaited."""
        if self.active:
            self.active = False
            link = self.link
            link.mav.mav.command_long_send(link.target_system, link.target_component, GRANT_CMD, 0, END,
                                           0, 0, 0, 0, 0, 0)
            set_intervals(link, QUIET_STREAMS, 0)  # the link's defaults again, for whoever flies on it next
            if hasattr(link, "outgoing"):
                link.outgoing.stop()

    # ------------------------------------------------------------------ the exchange
    def _grant(self, grant: Grant, first: bool = False, after_ms: int | None = None,
               work: Callable[[], None] | None = None):
        """Send `grant` until its answer and its snapshot are in; returns the COMMAND_ACK. `work` runs once, after the
        first send: the vehicle simulates meanwhile, and the waits count from when it is done."""
        link = self.link
        s = link.state
        answers: list = []

        def on_ack(msg) -> None:
            if msg.get_type() == "COMMAND_ACK" and msg.command == GRANT_CMD:
                answers.append(msg)

        def final(msg) -> bool:
            if msg.result != mavlink.MAV_RESULT_ACCEPTED:
                return msg.result != mavlink.MAV_RESULT_IN_PROGRESS
            reached = msg.result_param2
            if first:
                return True
            if reached >= grant.until_ms:
                return True
            return after_ms is not None and bool(msg.progress & (ARRIVED | OFF_TARGET)) and reached > after_ms

        params = grant.params()
        link.listeners.append(on_ack)
        try:
            heard = first_sent = time.monotonic()  # heard: the last sign the vehicle has this grant (any answer)
            seen = 0
            resend_at = 0.0  # send at once
            sends = 0
            ack_at = None
            while True:
                now = time.monotonic()
                if len(answers) > seen:
                    if sends == 1 and not seen and grant.until_ms <= self.clock_ms:
                        sample = now - first_sent  # answered at once: a pure round trip
                        self.rtt_s = sample if self.rtt_s is None else 0.8 * self.rtt_s + 0.2 * sample
                    seen, heard = len(answers), now
                ack = next((a for a in reversed(answers) if final(a)), None)
                if ack is not None:
                    if ack.result != mavlink.MAV_RESULT_ACCEPTED or self._snapshot_in(ack.result_param2):
                        break
                    if ack_at is None:  # the answer came before (some of) its snapshot: wait a little, then ask again
                        ack_at = now
                        resend_at = min(resend_at, now + SNAPSHOT_GRACE_S)
                if now >= resend_at:
                    link.mav.mav.command_long_send(link.target_system, link.target_component, GRANT_CMD, 0, *params)
                    if not sends:
                        first_sent = now
                        if self._answered_at is not None:
                            self.longest_hold_s = max(self.longest_hold_s, now - self._answered_at)
                    sends += 1
                    resend_at, ack_at = now + (RESEND_S if seen else self._resend_s()), None
                    if work is not None:
                        if hasattr(link, "outgoing"):
                            link.outgoing.flush()  # the grant on the wire first (it waits for the next read otherwise)
                        began = time.monotonic()
                        work()
                        work, spent = None, time.monotonic() - began
                        self.work_s += spent
                        # the answer may be waiting unread: no resend, no give-up, no round trip for the work's time
                        first_sent, heard, resend_at = first_sent + spent, heard + spent, resend_at + spent
                        continue
                if now - heard > GIVE_UP_S:
                    raise LinkError(f"the vehicle did not answer the lockstep grant (MAV_CMD_USER_1) within "
                                    f"{GIVE_UP_S:g} s")
                link.pump(0.02)
        finally:
            link.listeners.remove(on_ack)
        self.resends += sends - 1
        self._answered_at = time.monotonic()
        if ack.result == mavlink.MAV_RESULT_ACCEPTED:
            self.grants += 1
            self.clock_ms = ack.result_param2
            s.time_s = max(s.time_s, self.clock_ms / 1000.0)
            if ack.progress & LAPSED and not first:
                self.lapses += 1
                if self.lapses == 1:
                    self.notice(f"lockstep lapsed before t = {self.clock_ms / 1000:.1f} s: the vehicle ran free (the "
                                "pilot was silent longer than its timeout); this flight will not repeat exactly")
        elif not first:
            raise LinkError(f"the vehicle refused the lockstep grant: {link.last_text()}")
        return ack

    def _resend_s(self) -> float:
        """How long to wait for the first answer to a grant before sending it again."""
        if self.rtt_s is None:
            return RESEND_S
        return min(RESEND_S, max(MIN_RESEND_S, 3.0 * self.rtt_s))

    def _snapshot_in(self, reached_ms: int) -> bool:
        """True when the position and the range of instant `reached_ms` have arrived."""
        s = self.link.state
        return s.pos_ms == reached_ms and s.range_ms == reached_ms
