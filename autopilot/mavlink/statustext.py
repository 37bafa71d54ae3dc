"""The vehicle's STATUSTEXT sender: ArduPilot's chunking (protocol.statustext), its length cap.

A text that fits in one message goes out with ``id = 0``; a longer one is cut into
50-character chunks sharing one non-zero 16-bit ``id``, ending with a chunk shorter than 50
characters (an empty one when the length is a multiple of 50), as ArduPilot's
``GCS::send_textv`` does. The splitting and the messages come from `protocol.statustext`,
shared with the ground station; what is the vehicle's own is the 250-character cap.
"""

from __future__ import annotations

from autopilot.mavlink.dialect import mavlink
from protocol.statustext import CHUNK, TextIds, statustext_messages

MAX_TEXT = 250
"""Longest text sent; longer ones are cut (ArduPilot's print buffer holds a few chunks too)."""
__all__ = ["CHUNK", "MAX_TEXT", "StatustextChunker"]


class StatustextChunker:
    """Turns one text into the STATUSTEXT messages that carry it; owns the chunk id counter."""

    def __init__(self) -> None:
        self._ids = TextIds()

    def messages(self, severity: int, text: str) -> list[mavlink.MAVLink_statustext_message]:
        """The STATUSTEXT messages for `text` (one when it fits, chunks when longer)."""
        return statustext_messages(str(text)[:MAX_TEXT], self._ids, severity)
