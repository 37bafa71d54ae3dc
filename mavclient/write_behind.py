"""What the pilot sends between two reads goes out as one datagram (while it holds the vehicle's clock).

A decision takes the pilot several messages (the decision and its companion, the move's target, the grant);
sent one by one, each datagram wakes the vehicle waiting in select() once more, and on a busy 2-core machine each
wake-up costs a scheduling delay. Gathered, the vehicle reads them all at one wake-up and handles them in the order
sent, at the same held instant as before, so the flight is the same. MAVLink frames may share a datagram (every
parser here and pymavlink parse a datagram as a stream of frames).

Only the thread that made the link gathers: the heartbeat thread's sends go at once, so a pilot thinking for
seconds still sounds alive; what was gathered goes out just before them, since it was packed (sequence numbers,
signing timestamps) before them, and a signed receiver drops a frame whose timestamp is older than the last it took.
"""

from __future__ import annotations

import threading

MAX_DATAGRAM = 1200
"""Bytes gathered at most before they are sent (below a typical path MTU, so nothing is fragmented)."""


class WriteBehind:
    """Gathers the owner thread's writes on a pymavlink connection until flush(), while `on`."""

    def __init__(self, conn, limit: int = MAX_DATAGRAM) -> None:
        self.raw = conn.write
        self.owner = threading.get_ident()
        self.limit = limit
        self.buf = bytearray()
        self.on = False
        self.lock = threading.Lock()
        conn.write = self.write  # pymavlink's MAVLink.send writes through the connection's write()

    def write(self, buf) -> None:
        """Send `buf`, or keep it for the next flush()."""
        with self.lock:
            if not self.on or threading.get_ident() != self.owner:
                self._flush()  # packed before `buf`: on the wire before it too
                self.raw(buf)
                return
            if self.buf and len(self.buf) + len(buf) > self.limit:
                self._flush()
            self.buf += buf

    def flush(self) -> None:
        """Send what was gathered, as one datagram."""
        with self.lock:
            self._flush()

    def _flush(self) -> None:
        if self.buf:
            data = bytes(self.buf)
            self.buf.clear()
            self.raw(data)

    def stop(self) -> None:
        """Send what was gathered and write at once from now on."""
        self.on = False
        self.flush()
