"""The live ground station: every decision on the network becomes STATUSTEXT and NAMED_VALUE_FLOAT.

For each DEBUG_FLOAT_ARRAY "xrl" it sends, from its own system/component id (252/190 by default;
MAVSDK's telemetry.status_text shows only texts from the vehicle's own system, so for MAVSDK
clients run it as component 190 of the vehicle's system, e.g. `xdrone station --sysid 1`):
one NAMED_VALUE_FLOAT per action ("P_left" ...), the short form (<= 50 characters, id 0), then
the long text as MAVLink 2 chunks. Everything is sent from one thread and the chunks of one text
go out back to back, so two chunked texts never interleave; every text starts with the step
number, so consecutive texts differ (MAVProxy drops a repeat within 2 s). Every message
received or sent is recorded in a .tlog.

With MAVLink 2 signing (`protocol.signing.apply_signing` on the connections, `xdrone station
--signing`) the station signs what it sends, and what arrives unsigned, badly signed or replayed
comes back from pymavlink as BAD_DATA: counted by kind in `rejected` (said once per kind), never
recorded, never explained.
"""

from __future__ import annotations

import select
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from introspection.explainer import Explainer, Explanation
from introspection.once import InOrder, SeenDecisions
from introspection.questions import Questions
from introspection.tlog import TlogWriter
from protocol.decision import DECISION_NAME, Decision, array_name
from protocol.decision_ack import MAX_ACK_STEPS, Ack, Request, Status, decode
from protocol.decision_ack import message as delivery_message
from protocol.decision_extension import EXTENSION_NAME, DecisionExtension
from protocol.mavlink import STATION_COMPID, STATION_SYSID, gcs_heartbeat, mavlink, mavutil, recv_datagram
from protocol.signing import REJECTED, rejection_kind
from protocol.statustext import Reassembler, TextIds, statustext_messages

HEARTBEAT_PERIOD = 1.0
"""Seconds between our heartbeats (wall clock: it tells other processes we are alive)."""
HELLOS = 3
"""Heartbeats at start-up that go with a broadcast REQUEST of no step: pilots that keep their decisions say
their STATUS, and the station asks for what it missed (docs/interfaces.md, "Delivery of decisions")."""
ACK_COPIES = 2
"""Copies of the acknowledgement of a new decision: the pilot waits for it before its next move, and a lossy
link loses both copies as often as it loses one squared."""
ACK_FOR_S = 30.0
"""A pilot heard within this many seconds gets the station's acknowledgement again with each heartbeat (a lost
acknowledgement is repaired without the pilot resending)."""


def explanation_messages(explanation: Explanation, text_ids: TextIds) -> list[Any]:
    """What the station sends for one decision: the short text, a NAMED_VALUE_FLOAT per action, the long text."""
    boot_ms = (explanation.decision.time_usec // 1000) % (1 << 32)
    # The short form first: it is what the latency benchmark and most ground stations show.
    msgs = statustext_messages(explanation.short, text_ids)
    msgs += [mavlink.MAVLink_named_value_float_message(boot_ms, name.encode(), value)
             for name, value in explanation.named_values()]
    return msgs + statustext_messages(explanation.long, text_ids)


class Station:
    """Explains decisions arriving on one or more pymavlink connections and answers on all of them."""

    def __init__(self, conns: Sequence[Any], tlog: TlogWriter | None = None, explainer: Explainer | None = None,
                 on_message: Callable[[Any], None] | None = None,
                 on_explanation: Callable[[Explanation], None] | None = None,
                 on_warning: Callable[[str], None] | None = None,
                 sysid: int = STATION_SYSID, compid: int = STATION_COMPID) -> None:
        # sysid/compid: who we are (the connections must have been opened with the same ids).
        self.conns = list(conns)
        self.sysid, self.compid = sysid, compid
        self.tlog = tlog
        self.explainer = explainer or Explainer()
        self.on_message = on_message
        self.on_explanation = on_explanation
        self.on_warning = on_warning or (lambda text: print(f"station: {text}", file=sys.stderr, flush=True))
        self.text_ids = TextIds()
        self._heard = Reassembler()
        """Other components' STATUSTEXTs, reassembled: a pilot's end of search gets the station's closing text."""
        self.decisions = 0
        self.bad_decisions = 0
        self.questions = Questions()
        """Explanations by step, answering "why not" COMMAND_LONGs (introspection/questions.py)."""
        self.seen = SeenDecisions()
        """Decisions already explained; `seen.repeats` counts the duplicates ignored."""
        self.order = InOrder()
        """Each pilot's decisions in step order, the missing ones asked for (`order.counts` says what it took)."""
        self._hellos = HELLOS
        self._lost_said = 0
        self.messages = 0
        self.bad_bytes = 0
        self.rejected = dict.fromkeys(REJECTED, 0)
        """Messages the signing check refused, by kind (unsigned, bad signature, replayed)."""
        self.last_message_time = time.monotonic()
        self._next_heartbeat = 0.0
        self._eof = [False] * len(self.conns)
        # Log files are read, never written to; with only those, pack our messages ourselves for the tlog.
        self._outputs = [c for c in self.conns if not self._is_file(c)]
        self._packer = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)

    # -- sending -----------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        """Send one message on every connection and record it once."""
        for conn in self._outputs:
            conn.mav.send(msg)
        if self.tlog is not None:
            if not self._outputs:
                msg.pack(self._packer)
            self.tlog.write(msg)

    def emit(self, explanation: Explanation) -> None:
        """Send the messages of one explanation, back to back, and flush the log."""
        for msg in explanation_messages(explanation, self.text_ids):
            self.send(msg)
        if self.tlog is not None:
            self.tlog.flush()

    def heartbeat(self, now: float | None = None) -> None:
        """Send our heartbeat when it is due (with it, at start-up a hello, then the pilots' acknowledgements)."""
        now = time.monotonic() if now is None else now
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + HEARTBEAT_PERIOD
            # Recorded too, so the log shows the station was there (MAVProxy logs its own heartbeats).
            self.send(gcs_heartbeat())
            if not self._outputs:
                return
            if self._hellos > 0:
                self._hellos -= 1
                self.send(delivery_message(Request(0)))
            for source, pilot in self.order.pilots.items():
                if pilot.flight is not None and now - pilot.heard < ACK_FOR_S:
                    self._ack(source)

    def service(self, now: float | None = None) -> None:
        """Ask the pilots for the decisions missing before the ones held; explain what giving up on a gap releases."""
        if not self._outputs:
            return
        requests, released = self.order.due(time.monotonic() if now is None else now)
        for source, flight, steps in requests:
            self.send(delivery_message(Request(flight, tuple(steps)), source))
        self._explain_all(released)
        self._say_lost()

    def _ack(self, source: tuple[int, int], step: int | None = None) -> None:
        """Acknowledge to a pilot what the station has: every step below `below`, the held ones, `step`."""
        flight, below, held = self.order.ack(source)
        steps = held if step is None or step < below or step in held else (step,) + held
        self.send(delivery_message(Ack(flight, below, steps[:MAX_ACK_STEPS]), source))

    def _say_lost(self) -> None:
        lost = self.order.counts.lost
        if lost > self._lost_said:
            self.on_warning(f"gave up on {lost - self._lost_said} decision(s) the pilot did not send again "
                            f"({lost} lost in all)")
            self._lost_said = lost

    # -- receiving ---------------------------------------------------------------------------
    def handle(self, msg: Any) -> None:
        """Process one received message."""
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            kind = rejection_kind(msg)
            if kind is not None:
                self.rejected[kind] += 1
                if self.rejected[kind] == 1:
                    self.on_warning(f"signing: rejecting {kind} messages (counted)")
                return
            self.bad_bytes += len(getattr(msg, "data", b"") or b"")
            return
        if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == self.compid:
            return  # our own messages echoed back (e.g. by a router): already recorded when sent
        self.messages += 1
        self.last_message_time = time.monotonic()
        name = array_name(msg)  # None for every message but DEBUG_FLOAT_ARRAY
        if name == DECISION_NAME:
            self._decision(msg)  # recorded when it is explained: the log holds decisions in the order explained
            if self.on_message is not None:
                self.on_message(msg)
            return
        self._record(msg)
        if mtype == "TUNNEL" and self._outputs:
            self._delivery(msg)
        if mtype == "STATUSTEXT" and msg.get_srcComponent() != STATION_COMPID:
            whole = self._heard.add(msg)
            closing = self.explainer.closing(whole.text) if whole is not None else None
            if closing is not None:
                for out in statustext_messages(closing, self.text_ids, mavlink.MAV_SEVERITY_NOTICE):
                    self.send(out)
                if self.tlog is not None:
                    self.tlog.flush()
        if mtype == "COMMAND_LONG" and Questions.addressed(msg, self.sysid, self.compid):
            self._reply(self.questions.command_reply(msg, self.text_ids))
        if name == EXTENSION_NAME:
            try:
                self.explainer.note_extension(DecisionExtension.from_message(msg),
                                              (msg.get_srcSystem(), msg.get_srcComponent()))
            except ValueError as exc:
                self.on_warning(f"ignored a bad decision extension from {msg.get_srcSystem()}/"
                                f"{msg.get_srcComponent()}: {exc}")
        if self.on_message is not None:
            self.on_message(msg)

    def _record(self, msg: Any) -> None:
        if self.tlog is not None:
            self.tlog.write(msg, getattr(msg, "_timestamp", None))

    def _decision(self, msg: Any) -> None:
        """A decision arrived: acknowledged, then explained now, or held until the steps before it came."""
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        first = self.seen.first_time(msg)
        try:
            step = Decision.from_message(msg).step
        except ValueError:
            self._explain_all([(msg, first)])  # refused (and said) once, as the replay refuses it
            return
        if not first:
            if self._outputs:
                self._ack(source, step)  # a resend: its acknowledgement was lost
            if not self.order.copy(source, step, msg):
                self._record(msg)
            return
        ready = self.order.arrive(source, step, msg, time.monotonic()) if self._outputs else [(msg, True)]
        if self._outputs:
            for _ in range(ACK_COPIES):
                self._ack(source, step)
        self._explain_all(ready)

    def _explain_all(self, ready: list[tuple[Any, bool]]) -> None:
        """Record each message and explain those marked (a held decision's copies are only recorded)."""
        for msg, explain in ready:
            if self.tlog is not None:  # stamped now: a held decision is recorded when it is explained
                self.tlog.write(msg)
            if explain:
                self._explain(msg)

    def _explain(self, msg: Any) -> None:
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        try:
            decision = Decision.from_message(msg)  # one decoder for live and replay: the same decisions refused
            explanation = self.explainer.explain(decision, source)
        except ValueError as exc:
            self.bad_decisions += 1
            self.on_warning(f"ignored a bad decision from {source[0]}/{source[1]}: {exc}")
            return
        self.decisions += 1
        self.questions.add(explanation)
        self.emit(explanation)
        if self.on_explanation is not None:
            self.on_explanation(explanation)

    def _delivery(self, msg: Any) -> None:
        """A pilot's STATUS: it keeps its decisions; from now on they are explained in step order."""
        try:
            item = decode(msg)
        except ValueError as exc:
            self.on_warning(f"ignored a bad delivery message from {msg.get_srcSystem()}: {exc}")
            return
        if isinstance(item, Status):
            source = (msg.get_srcSystem(), msg.get_srcComponent())
            self._explain_all(self.order.status(source, item.flight, item.latest, time.monotonic()))

    def _reply(self, msgs: list[Any]) -> None:
        for out in msgs:
            self.send(out)
        if self.tlog is not None:
            self.tlog.flush()

    def poll(self, timeout: float) -> int:
        """Wait up to `timeout` s for input, process everything available; return the messages handled."""
        fds = {conn.fd: conn for conn, eof in zip(self.conns, self._eof)
               if not eof and getattr(conn, "fd", None) is not None}
        ready: list[Any] = []
        if fds:
            try:
                readable, _, _ = select.select(list(fds), [], [], timeout)
            except (OSError, ValueError):
                readable = list(fds)
            ready = [fds[fd] for fd in readable]
        # Files and devices without a usable fd are simply read.
        ready += [c for c, eof in zip(self.conns, self._eof) if not eof and getattr(c, "fd", None) is None]
        handled = 0
        for conn in ready:
            if isinstance(conn, mavutil.mavudp):  # whole datagrams: garbage cannot swallow the next one
                for msg in recv_datagram(conn) or ():
                    self._handle_safely(msg)
                    handled += 1
                continue
            while True:
                msg = conn.recv_msg()
                if msg is None:
                    if self._is_file(conn):
                        self._eof[self.conns.index(conn)] = True
                    break
                self._handle_safely(msg)
                handled += 1
        return handled

    def _handle_safely(self, msg: Any) -> None:
        try:
            self.handle(msg)
        except Exception as exc:  # one odd message must not take the ground station down
            self.on_warning(f"error handling {msg.get_type()} from {msg.get_srcSystem()}: {exc!r}")

    @staticmethod
    def _is_file(conn: Any) -> bool:
        return isinstance(conn, mavutil.mavlogfile)  # mavmmaplog (.tlog) is one too

    @property
    def finished(self) -> bool:
        """True when every connection is a file that has been read to its end."""
        return all(self._eof)

    def run(self, should_stop: Callable[[], bool], duration: float | None = None,
            max_decisions: int | None = None, idle_timeout: float | None = None,
            on_tick: Callable[[], None] | None = None) -> str:
        """Serve until stopped; return why it stopped ("stopped", "duration", "decisions", "idle", "eof")."""
        start = time.monotonic()
        while True:
            now = time.monotonic()
            if should_stop():
                return "stopped"
            if duration is not None and now - start >= duration:
                return "duration"
            if max_decisions is not None and self.decisions >= max_decisions:
                return "decisions"
            if idle_timeout is not None and now - self.last_message_time >= idle_timeout:
                return "idle"
            if self.finished:
                return "eof"
            self.heartbeat(now)
            self.poll(0.05)
            self.service()
            if on_tick is not None:
                on_tick()
