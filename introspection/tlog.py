"""Writing telemetry logs (.tlog) the way MAVProxy does: 8-byte big-endian microseconds, then the packet."""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import Any


class TlogWriter:
    """Appends MAVLink packets with their timestamps; pymavlink's mavlink_connection(path) reads it back."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        self.count = 0

    def write(self, msg: Any, timestamp: float | None = None) -> None:
        """Record one message (received or sent) at `timestamp` (seconds since the epoch, default now)."""
        buf = msg.get_msgbuf()
        if not buf:  # a message never packed has no bytes to record
            return
        stamp = time.time() if timestamp is None else timestamp
        # MAVProxy clears the two low bits (they carry the link number); do the same.
        usec = int(stamp * 1.0e6) & ~3
        self._f.write(struct.pack(">Q", usec) + bytes(buf))
        self.count += 1

    def flush(self) -> None:
        """Push buffered records to the file (done at every decision so a crash loses little)."""
        self._f.flush()

    def close(self) -> None:
        """Flush and close the file."""
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
