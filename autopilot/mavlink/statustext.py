"""STATUSTEXT with ArduPilot's chunking of texts longer than 50 characters.

MAVLink 2 extended STATUSTEXT with ``id`` and ``chunk_seq``: a text that fits in one message
goes out with ``id = 0``; a longer one is cut into 50-character chunks sharing one non-zero
``id`` (a 16-bit counter that skips 0), ``chunk_seq`` counting from 0. The sequence ends with
the first chunk shorter than 50 characters, so a text whose length is a multiple of 50 gets a
final empty chunk, as ArduPilot's ``GCS::send_textv`` does. This module is reusable by any
sender (the vehicle uses it; nothing in it knows about the vehicle).
"""

from __future__ import annotations

from autopilot.mavlink.dialect import mavlink

CHUNK = 50
"""Characters per STATUSTEXT message (the field is 50 bytes, not null-terminated when full)."""
MAX_TEXT = 250
"""Longest text sent; longer ones are cut (ArduPilot's print buffer holds a few chunks too)."""


class StatustextChunker:
    """Turns one text into the STATUSTEXT messages that carry it; owns the chunk id counter."""

    def __init__(self) -> None:
        self._next_id = 0

    def _new_id(self) -> int:
        self._next_id = (self._next_id + 1) & 0xFFFF
        if self._next_id == 0:
            self._next_id = 1
        return self._next_id

    def messages(self, severity: int, text: str) -> list[mavlink.MAVLink_statustext_message]:
        """The STATUSTEXT messages for `text` (one when it fits, chunks when longer)."""
        data = _encode(text)
        if len(data) <= CHUNK:
            return [mavlink.MAVLink_statustext_message(severity, data, 0, 0)]
        ident = self._new_id()
        out = []
        seq = 0
        while True:
            piece = data[seq * CHUNK:(seq + 1) * CHUNK]
            out.append(mavlink.MAVLink_statustext_message(severity, piece, ident, seq))
            if len(piece) < CHUNK:
                break
            seq += 1
        return out


def _encode(text: str) -> bytes:
    """Text as ASCII-safe bytes, cut to MAX_TEXT (non-ASCII would break some ground stations)."""
    clean = "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in str(text))
    return clean[:MAX_TEXT].encode("ascii")


class StatustextAssembler:
    """Reassembles chunked STATUSTEXT per (sysid, compid, id); used by tests and listeners."""

    def __init__(self) -> None:
        self._parts: dict[tuple[int, int, int], dict[int, str]] = {}

    def add(self, msg) -> str | None:
        """Feed one STATUSTEXT; returns the whole text once its last chunk has arrived."""
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "replace")
        text = text.split("\x00", 1)[0]
        ident = getattr(msg, "id", 0) or 0
        if ident == 0:
            return text
        key = (msg.get_srcSystem(), msg.get_srcComponent(), ident)
        parts = self._parts.setdefault(key, {})
        parts[getattr(msg, "chunk_seq", 0)] = text
        if len(text) < CHUNK:
            del self._parts[key]
            return "".join(parts[i] for i in sorted(parts))
        return None
