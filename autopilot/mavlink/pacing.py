"""What one link may send per wall-clock second, and the order: texts before telemetry.

Each link has a bandwidth budget (``SR_BUDGET_BPS`` bytes per wall-clock second, as a radio's baud
rate limits a real link), kept as a token bucket. Everything that is not periodic telemetry
(STATUSTEXT, COMMAND_ACK, parameter and mission replies, MISSION_ITEM_REACHED, and what the
router forwards from other systems and components, e.g. the ground station's explanations) is
*queued*: it goes out in order as soon as the budget allows, and is never dropped. Telemetry is
sent only when nothing is waiting and the budget has room; otherwise that sample is skipped
(the next one comes at its next period). A slow link therefore loses telemetry samples, never
an explanation.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

from autopilot.mavlink.links import Link, Peer

BURST_S = 0.2
"""The bucket holds this many seconds of budget: a burst of texts goes out at once."""
MIN_BURST_BYTES = 1024
"""The bucket holds at least this much, so one long text (5 chunks) never waits."""
MAX_QUEUE = 20000
"""Messages waiting on one link before the oldest are given up (only a link far over budget)."""


class LinkPacer:
    """The budget and the priority queue of one link."""

    __slots__ = ("link", "budget", "clock", "tokens", "_last", "queue", "stats")

    def __init__(self, link: Link, budget: Callable[[], float], clock: Callable[[], float], stats: dict) -> None:
        self.link = link
        self.budget = budget
        self.clock = clock
        self.tokens = 0.0
        self._last = clock()
        self.queue: deque = deque()
        self.stats = stats

    def _refill(self) -> float:
        """Add the budget earned since the last look; the bytes per second (0 = unlimited)."""
        bps = self.budget()
        now = self.clock()
        if bps > 0:
            cap = max(bps * BURST_S, MIN_BURST_BYTES)
            self.tokens = min(cap, self.tokens + (now - self._last) * bps)
        self._last = now
        return bps

    def push(self, buf: bytes, to: Peer | None = None, exclude: Peer | None = None) -> None:
        """Queue an event for one peer (`to`) or every peer but `exclude`; sent at once if the budget allows."""
        if len(self.queue) >= MAX_QUEUE:
            self.queue.popleft()
            self.stats["events_lost"] = self.stats.get("events_lost", 0) + 1
        self.queue.append((buf, to, exclude))
        self.flush()

    def flush(self) -> None:
        """Send queued events while the budget lasts (one may overdraw it, so a long one always goes)."""
        if not self.queue:
            return
        unlimited = self._refill() <= 0
        queue, link = self.queue, self.link
        while queue and (unlimited or self.tokens > 0):
            buf, to, exclude = queue.popleft()
            if to is not None:
                if to in link.peers:
                    to.send(buf)
            else:
                link.send_all(buf, exclude)
            if not unlimited:
                self.tokens -= len(buf)
        if queue:
            self.stats["events_delayed"] = self.stats.get("events_delayed", 0) + 1

    def telemetry_ok(self, nbytes: int) -> bool:
        """True when a telemetry sample of `nbytes` may go now (nothing queued, budget left); charges it."""
        if self.queue:
            self.flush()
            if self.queue:
                return False
        if self._refill() <= 0:
            return True
        if self.tokens < nbytes:
            return False
        self.tokens -= nbytes
        return True
