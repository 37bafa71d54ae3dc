"""STATUSTEXT in MAVLink 2: splitting a long text into chunks and putting chunks back together.

MAVLink 2 STATUSTEXT carries 50 characters plus `id` and `chunk_seq`. A text of at most 50
characters goes out alone with id = 0. A longer one gets a non-zero id shared by all its chunks,
chunk_seq = 0, 1, ...; the last chunk is shorter than 50 characters (so null-terminated on the
wire), and a text whose length is a multiple of 50 gets an empty final chunk — the way
ArduPilot's GCS_MAVLINK sends them, so that a receiver knows the text is complete.

The one implementation for every sender and listener of the project: the vehicle's endpoint,
the ground station, its console and the log replay.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from protocol.mavlink import mavlink

CHUNK = 50


def ascii_text(text: str) -> bytes:
    """Printable ASCII bytes of `text` (others become '?'): STATUSTEXT is a C char array, and
    control or non-ASCII characters break some ground stations."""
    return "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in str(text)).encode("ascii")


def split_text(text: str, text_id: int) -> list[tuple[bytes, int, int]]:
    """(text bytes, id, chunk_seq) for each STATUSTEXT needed to carry `text`."""
    data = ascii_text(text)
    if len(data) <= CHUNK:
        return [(data, 0, 0)]
    if not 1 <= text_id <= 0xFFFF:
        raise ValueError(f"a chunked STATUSTEXT needs an id in 1..65535, got {text_id}")
    pieces = [data[i:i + CHUNK] for i in range(0, len(data), CHUNK)]
    if len(pieces[-1]) == CHUNK:
        pieces.append(b"")
    if len(pieces) > 256:
        raise ValueError(f"text too long for one chunked STATUSTEXT ({len(data)} characters)")
    return [(piece, text_id, seq) for seq, piece in enumerate(pieces)]


class TextIds:
    """The next STATUSTEXT id of one component: 1..65535, wrapping and never 0."""

    def __init__(self) -> None:
        self._last = 0

    def next(self) -> int:
        """A fresh non-zero id."""
        self._last = self._last % 0xFFFF + 1
        return self._last


def statustext_messages(text: str, text_ids: TextIds,
                        severity: int = mavlink.MAV_SEVERITY_INFO) -> list[mavlink.MAVLink_statustext_message]:
    """One text as STATUSTEXT messages: alone (id 0) when it fits, else chunks sharing a fresh id from `text_ids`."""
    text = str(text)
    # ascii_text() keeps the length, so the text needs chunks exactly when it is longer than one.
    text_id = text_ids.next() if len(text) > CHUNK else 0
    return [mavlink.MAVLink_statustext_message(severity, piece, cid, seq) for piece, cid, seq in split_text(text, text_id)]


def _text_of(msg: Any) -> str:
    text = msg.text
    if isinstance(text, bytes):
        text = text.split(b"\0", 1)[0].decode("ascii", "replace")
    return text.split("\0", 1)[0]


@dataclass(frozen=True)
class StatusText:
    """One whole text as a receiver shows it."""

    sysid: int
    compid: int
    severity: int
    text: str
    complete: bool = True
    timestamp: float = 0.0


@dataclass
class _Pending:
    severity: int
    chunks: dict[int, str] = field(default_factory=dict)
    timestamp: float = 0.0


class Reassembler:
    """Turns received STATUSTEXT messages into whole texts, joining MAVLink 2 chunks by (sender, id)."""

    def __init__(self) -> None:
        self._pending: dict[tuple[int, int, int], _Pending] = {}

    def add(self, msg: Any) -> StatusText | None:
        """Feed one STATUSTEXT; return the whole text once complete, else None."""
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        text = _text_of(msg)
        stamp = float(getattr(msg, "_timestamp", 0.0) or 0.0)
        text_id = int(getattr(msg, "id", 0) or 0)
        if text_id == 0:
            return StatusText(sysid, compid, msg.severity, text, True, stamp)
        key = (sysid, compid, text_id)
        seq = int(getattr(msg, "chunk_seq", 0) or 0)
        pending = self._pending.get(key)
        if pending is None or seq == 0 and pending.chunks:
            # A new text reusing the id: whatever was pending under it is lost; start over.
            pending = self._pending[key] = _Pending(msg.severity, timestamp=stamp)
        pending.chunks[seq] = text
        if len(text) >= CHUNK:
            return None
        del self._pending[key]
        complete = sorted(pending.chunks) == list(range(seq + 1))
        joined = "".join(pending.chunks[i] for i in sorted(pending.chunks))
        return StatusText(sysid, compid, pending.severity, joined, complete, pending.timestamp)

    def flush(self) -> list[StatusText]:
        """Texts still waiting for their last chunk (e.g. at the end of a log), marked incomplete."""
        out = [StatusText(k[0], k[1], p.severity, "".join(p.chunks[i] for i in sorted(p.chunks)), False, p.timestamp)
               for k, p in self._pending.items()]
        self._pending.clear()
        return out
