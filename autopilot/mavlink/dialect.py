"""The one place that picks the MAVLink dialect: ArduPilot's, version 2 framing."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["mavlink", "new_codec"]


def new_codec(system: int = 1, component: int = 1) -> mavlink.MAVLink:
    """A MAVLink 2 encoder/parser that never raises on bad bytes (robust parsing)."""
    codec = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    codec.robust_parsing = True
    return codec
