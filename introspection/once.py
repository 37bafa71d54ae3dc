"""Each decision is explained once: a datagram a link duplicated (or a router forwarded twice) is recognised.

A repeated DEBUG_FLOAT_ARRAY decision from the same source with the same time, array id and payload is the
same decision; explaining it again would show the operator a second text and count its Q-values twice in the
per-state history that normalises the probabilities. The message is still recorded (the tlog keeps what came).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from protocol.decision_ack import MAX_ACK_STEPS, MAX_REQUEST_STEPS

RECENT = 256
"""Decisions remembered per source: far more than a link's reordering window, bounded for long flights."""


class SeenDecisions:
    """Recent decisions per source (sysid, compid); `first_time` is False for a repeat of one of them."""

    def __init__(self, recent: int = RECENT) -> None:
        self.recent = recent
        self.repeats = 0
        self._recent: dict[tuple[int, int], dict[tuple, None]] = {}
        """Per source, the recent keys in arrival order (a dict keeps insertion order: an ordered set)."""

    def first_time(self, msg: Any) -> bool:
        """True the first time this decision message is seen; a repeat is counted and gives False."""
        keys = self._recent.setdefault((msg.get_srcSystem(), msg.get_srcComponent()), {})
        key = (int(msg.time_usec), int(msg.array_id), tuple(msg.data))
        if key in keys:
            self.repeats += 1
            return False
        keys[key] = None
        if len(keys) > self.recent:
            del keys[next(iter(keys))]  # the oldest
        return True


REQUEST_GRACE_S = 0.25
"""Wall-clock seconds a step may be missing before the station asks for it: a pilot's STATUS travels just ahead
of its decision, which is not lost for being a few milliseconds behind."""
REQUEST_PERIOD_S = 0.5
"""Wall-clock seconds between two requests for the same step."""
REQUESTS = 12
"""Requests for one step before the station gives up on it (counted as lost, said once) and explains what it
holds after it: 6 s, longer than a pilot's own resends of a decision at a slow link's timeout."""


@dataclass
class Pilot:
    """One pilot's decisions as the station explains them: in step order once the pilot says it keeps them."""

    flight: int | None = None
    """The pilot's flight (its STATUS); None: a pilot that never said it keeps its decisions, explained as they come."""
    next: int = 0
    """Every step below it is explained or given up."""
    latest: int = -1
    done: set[int] = field(default_factory=set)
    held: dict[int, list[Any]] = field(default_factory=dict)
    """Decisions that came ahead of a missing step, with the copies that followed them (recorded on release)."""
    missing_since: dict[int, float] = field(default_factory=dict)
    asked: dict[int, tuple[int, float]] = field(default_factory=dict)
    """Step -> (requests sent, when the last went)."""
    lost: set[int] = field(default_factory=set)
    out_of_order: list[int] = field(default_factory=list)
    """Steps explained as they came while in sequence: a next flight's first decisions, ahead of its STATUS."""
    heard: float = 0.0


@dataclass
class Delivery:
    """What the station did to get every decision: counts for its log and the mission report."""

    held: int = 0
    requested: int = 0
    recovered: int = 0
    """Steps that arrived after the station held a later one or asked for them."""
    lost: int = 0
    late: int = 0
    """Steps that arrived after the station had given up on them (explained then, out of order)."""


class InOrder:
    """Puts each pilot's decisions in step order: holds those ahead of a gap, asks for the gap, gives up bounded."""

    def __init__(self) -> None:
        self.pilots: dict[tuple[int, int], Pilot] = {}
        self.counts = Delivery()

    def pilot(self, source: tuple[int, int]) -> Pilot:
        """The state of one pilot (created on first sight)."""
        return self.pilots.setdefault(source, Pilot())

    def status(self, source: tuple[int, int], flight: int, latest: int, now: float) -> list[tuple[Any, bool]]:
        """A pilot's STATUS: in sequence from now on (a new flight starts over); returns decisions released."""
        p = self.pilot(source)
        p.heard = now
        out: list[tuple[Any, bool]] = []
        if p.flight != flight:
            if p.flight is not None:  # the previous flight is over: what it holds goes out, its gaps are lost
                out = [g for step in sorted(p.held) for g in _group(p.held[step])]
                self.counts.lost += len(set(range(p.next, p.latest + 1)) - p.done - set(p.held))
                self.pilots[source] = p = Pilot(heard=now, done=set(p.out_of_order))
            p.flight = flight
        p.latest = max(p.latest, latest)
        self._missing(p, now)
        return out + self._release(p)

    def arrive(self, source: tuple[int, int], step: int, msg: Any, now: float) -> list[tuple[Any, bool]]:
        """A decision seen for the first time: (message, explain it) to handle now, in order (none while it waits)."""
        p = self.pilot(source)
        p.heard = now
        if p.flight is not None and step > self._advance(p) and step not in p.done:
            if step not in p.held:
                self.counts.held += 1
                p.held[step] = [msg]
            p.latest = max(p.latest, step)
            self._missing(p, now)
            return []
        if p.flight is not None and step in p.lost:
            p.lost.discard(step)
            self.counts.late += 1
        elif p.flight is not None and step < p.next:
            p.out_of_order = (p.out_of_order + [step])[-16:]
        if step in p.asked or now - p.missing_since.get(step, now) >= REQUEST_GRACE_S:
            self.counts.recovered += 1  # missing a while, not merely a few milliseconds behind its STATUS
        p.done.add(step)
        p.latest = max(p.latest, step)
        return [(msg, True)] + self._release(p)

    def copy(self, source: tuple[int, int], step: int, msg: Any) -> bool:
        """A repeat of a decision: True when it is kept with its held original (recorded with it, later)."""
        p = self.pilots.get(source)
        if p is None or step not in p.held:
            return False
        p.held[step].append(msg)
        return True

    def due(self, now: float) -> tuple[list[tuple[tuple[int, int], int, list[int]]], list[tuple[Any, bool]]]:
        """The requests to send now (source, flight, steps) and the decisions released by giving up on a gap."""
        requests, out = [], []
        for source, p in self.pilots.items():
            if p.flight is None:
                continue
            steps: list[int] = []
            for step in range(self._advance(p), p.latest + 1):
                if step in p.done or step in p.held:
                    continue
                since = p.missing_since.setdefault(step, now)
                sent, last = p.asked.get(step, (0, since - REQUEST_PERIOD_S))
                if now - since < REQUEST_GRACE_S or now - last < REQUEST_PERIOD_S:
                    continue
                if sent >= REQUESTS:
                    p.lost.add(step)
                    p.done.add(step)
                    self.counts.lost += 1
                    continue
                p.asked[step] = (sent + 1, now)
                self.counts.requested += 1
                steps.append(step)
                if len(steps) >= MAX_REQUEST_STEPS:
                    break
            if steps:
                requests.append((source, p.flight, steps))
            out += self._release(p)
        return requests, out

    def ack(self, source: tuple[int, int]) -> tuple[int, int, tuple[int, ...]]:
        """(flight, below, held steps) to acknowledge to a pilot: everything below `below`, and those held."""
        p = self.pilot(source)
        return p.flight or 0, self._advance(p) if p.flight is not None else 0, tuple(sorted(p.held)[:MAX_ACK_STEPS])

    def _missing(self, p: Pilot, now: float) -> None:
        """Note since when each step before the newest known is missing (asked for after a grace)."""
        for step in range(self._advance(p), p.latest + 1):
            if step not in p.done and step not in p.held:
                p.missing_since.setdefault(step, now)

    @staticmethod
    def _advance(p: Pilot) -> int:
        while p.next in p.done:
            p.done.discard(p.next)  # below `next` is done: the set holds only what came ahead
            p.missing_since.pop(p.next, None)
            p.asked.pop(p.next, None)
            p.next += 1
        return p.next

    def _release(self, p: Pilot) -> list[tuple[Any, bool]]:
        out: list[tuple[Any, bool]] = []
        while True:
            nxt = self._advance(p)
            if nxt not in p.held:
                return out
            out += _group(p.held.pop(nxt))
            p.done.add(nxt)


def _group(msgs: list[Any]) -> list[tuple[Any, bool]]:
    """A held decision and its copies: (message, True) to explain, then (copy, False) only to record."""
    return [(m, i == 0) for i, m in enumerate(msgs)]
