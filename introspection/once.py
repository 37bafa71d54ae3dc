"""Each decision is explained once: a datagram a link duplicated (or a router forwarded twice) is recognised.

A repeated DEBUG_FLOAT_ARRAY decision from the same source with the same time, array id and payload is the
same decision; explaining it again would show the operator a second text and count its Q-values twice in the
per-state history that normalises the probabilities. The message is still recorded (the tlog keeps what came).
"""

from __future__ import annotations

from typing import Any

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
