"""How the pilot's decisions reach the station: sent, acknowledged, resent until acknowledged (bounded), kept.

Each decision (its companion first) goes out once, as its move starts, after a STATUS saying which flight it
belongs to and that the pilot keeps it (protocol/decision_ack.py). A station acknowledges what it receives;
once one has (or has announced itself), `settle()`, after the move and before the next decision, resends
what is unacknowledged after a timeout, a few times at most, as MAVLink's mission protocol does, and waits
for the acknowledgements. With no station heard it returns at once: scripts, MAVProxy-only tests and
`xdrone fly` alone do not wait. Every decision is kept, so a station that starts late or restarts asks for
the steps it lacks (REQUEST) and gets them, whenever it asks.

Waits count wall-clock time: they wait for another process (design.md, "Two clocks").
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass

from protocol.decision import Decision
from protocol.decision_ack import Ack, Request, Status, addressed_to, decode, message
from protocol.decision_extension import DecisionExtension

ATTEMPTS = 10
"""Sends of one decision before `settle` stops waiting for it. A try needs the decision to reach the station and
an acknowledgement to come back, two links each way: at 30 % loss per link and direction 0.7^4 = 24 % of the
round trips survive, but the station acknowledges every copy and again each second, so a try fails about half
the time, 10 in a row once in a thousand decisions (and the station still asks for a step it lacks)."""
FIRST_TIMEOUT_S = 1.0
"""Wall-clock seconds before the first resend, until a round trip has been measured."""
MIN_TIMEOUT_S, MAX_TIMEOUT_S = 0.1, 2.0
"""Bounds of the resend timeout, 1.5 times the smoothed round trip and 0.1 s (a local station answers in
milliseconds, one through a slow link in half a second)."""
COPIES_ON_LOSS = 2
"""Copies of each decision sent once the link has lost one: the tries of a lossy link then fail as often as
both copies are lost, 13 % instead of 36 % of them at 20 % loss on each of the two links to the station."""
CHECK_S = 0.02
"""While the move flies, what is due is resent at most this often (checked as messages arrive)."""
BURST = 16
"""Decisions resent at once (a station that starts late lacks many)."""
SILENT_SETTLES = 2
"""Settles in a row whose decisions all ran out of tries without one acknowledgement: the station is gone, and
`settle` stops waiting until a station is heard again."""


@dataclass
class Kept:
    """One decision as sent, and what became of it."""

    decision: Decision
    extension: DecisionExtension | None
    sent_at: float
    sends: int = 1
    acked: bool = False


class DecisionOutbox:
    """Sends each decision the pilot makes, keeps it, and resends it until a station acknowledges it."""

    def __init__(self, link, clock=time.monotonic) -> None:
        self.link = link
        self.clock = clock
        self.flight = random.SystemRandom().getrandbits(32) | 1
        """This flight's id on the wire (never 0, which a REQUEST uses for "any flight")."""
        self.kept: dict[int, Kept] = {}
        self.unacked: dict[int, Kept] = {}
        """The kept decisions no station has acknowledged yet, in step order."""
        self.station: tuple[int, int] | None = None
        """The station that acknowledged or announced itself (sysid, compid); None: nobody is waiting for us."""
        self.stations_heard = 0
        self.resends = 0
        self.requested = 0
        """Decisions sent again because a station asked for them by step."""
        self.requested_steps: set[int] = set()
        self.wait_s = 0.0
        self.srtt: float | None = None
        self._checked = 0.0
        self._silent = 0
        link.peer_listeners.append(self.on_message)  # a station of any system

    # -- sending ---------------------------------------------------------------------------
    @property
    def me(self) -> tuple[int, int]:
        """Our (sysid, compid) on the link."""
        mav = self.link.mav.mav
        return mav.srcSystem, mav.srcComponent

    def _send(self, kept: Kept) -> None:
        mav = self.link.mav
        for _ in range(COPIES_ON_LOSS if self.resends else 1):
            if kept.extension is not None:
                kept.extension.send(mav)
            kept.decision.send(mav)

    def send(self, decision: Decision, extension: DecisionExtension | None = None) -> None:
        """Publish one decision as its move starts: its STATUS, its companion, the decision; kept."""
        self.link.mav.mav.send(message(Status(self.flight, decision.step), self.station or (0, 0)))
        kept = Kept(decision, extension, self.clock())
        self.kept[decision.step] = self.unacked[decision.step] = kept
        self._send(kept)

    def _status(self, to: tuple[int, int]) -> None:
        latest = next(reversed(self.kept)) if self.kept else -1
        self.link.mav.mav.send(message(Status(self.flight, latest), to))

    def timeout(self) -> float:
        """Seconds to wait for an acknowledgement before sending again."""
        if self.srtt is None:
            return FIRST_TIMEOUT_S
        return min(MAX_TIMEOUT_S, max(MIN_TIMEOUT_S, 1.5 * self.srtt + 0.1))

    # -- receiving (called with every message the link pumps) -------------------------------
    def on_message(self, msg) -> None:
        """Take acknowledgements, answer requests, resend what is due while the move flies (a link listener)."""
        if msg.get_type() != "TUNNEL":
            if self.station is not None and self.unacked:
                now = self.clock()
                if now - self._checked >= CHECK_S:
                    self._checked = now
                    self._resend_due(now)
            return
        try:
            item = decode(msg)
        except ValueError:
            return  # not ours to fix: a garbled or foreign message
        if item is None or isinstance(item, Status) or not addressed_to(msg, *self.me):
            return
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.station != source:
            self.station = source
            self.stations_heard += 1
        self._silent = 0
        if isinstance(item, Ack):
            self._acked(item)
        else:
            self._requested(item, source)

    def _acked(self, ack: Ack) -> None:
        if ack.flight not in (0, self.flight):
            return  # for an earlier flight of ours
        # flight 0: a station that has not had our STATUS yet lists what it has, without an order
        below = ack.below if ack.flight else 0
        now = self.clock()
        for step in [s for s in ack.steps if s in self.unacked] + [s for s in self.unacked if s < below]:
            kept = self.unacked.pop(step, None)
            if kept is None:
                continue
            kept.acked = True
            if kept.sends == 1:  # Karn: only an unambiguous round trip measures the link
                rtt = now - kept.sent_at
                self.srtt = rtt if self.srtt is None else 0.875 * self.srtt + 0.125 * rtt

    def _requested(self, req: Request, source: tuple[int, int]) -> None:
        if req.flight not in (0, self.flight):
            return
        self._status(source)
        for step in req.steps:
            kept = self.kept.get(step)
            if kept is not None:
                self.requested += 1
                self.requested_steps.add(step)
                self._send(kept)

    # -- waiting ---------------------------------------------------------------------------
    def settle(self) -> None:
        """After the move, before the next decision: resend what is unacknowledged, bounded, and wait for it.

        Returns at once when no station has acknowledged or announced itself.
        """
        if self.station is None:
            return
        start = self.clock()
        heard_before = len(self.unacked)
        while self.station is not None:
            now = self.clock()
            waiting = [k for k in self.unacked.values() if k.sends < ATTEMPTS or now - k.sent_at < self.timeout()]
            if not waiting:
                break
            self._resend_due(now)
            self.link.pump(CHECK_S)
        self.wait_s += self.clock() - start
        if self.unacked and len(self.unacked) >= heard_before:
            self._silent += 1
            if self._silent >= SILENT_SETTLES:
                self.station = None  # gone: fly on without waiting; a station heard again is waited for again
        else:
            self._silent = 0

    def _resend_due(self, now: float) -> None:
        """Send again (a few at a time) the unacknowledged decisions whose timeout passed and that have tries left."""
        timeout = self.timeout()
        due = [k for k in self.unacked.values() if k.sends < ATTEMPTS and now - k.sent_at >= timeout][:BURST]
        if due:  # the STATUS first: a station that has just started learns it may ask for the steps before these
            self._status(self.station or (0, 0))
        for kept in due:
            kept.sends += 1
            kept.sent_at = now
            self.resends += 1
            self._send(kept)

    def as_dict(self) -> dict:
        """What the outbox did, for the flight log."""
        unacked = sorted(self.unacked)
        return {"sent": len(self.kept), "acknowledged": len(self.kept) - len(unacked), "resends": self.resends,
                "resent_steps": sorted(s for s, k in self.kept.items() if k.sends > 1),
                "requested": self.requested, "requested_steps": sorted(self.requested_steps)[:100],
                "unacknowledged_steps": unacked[:100],
                "stations_heard": self.stations_heard, "wait_s": round(self.wait_s, 3),
                "round_trip_s": None if self.srtt is None else round(self.srtt, 3)}
