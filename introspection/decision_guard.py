"""Decoding a received decision for the station and the replay: one path, so both refuse the same ones.

The range checks the fuzz campaign called for (docs/faults/fuzz.md) live in
`protocol.decision.check_ranges`, which `Decision.from_floats` applies to every decision.
"""

from __future__ import annotations

from typing import Any

from protocol.decision import Decision, check_ranges

__all__ = ["check_floats", "decode_decision"]

check_floats = check_ranges
"""The range checks of docs/interfaces.md (kept under the name the fuzz tests use)."""


def decode_decision(msg: Any) -> Decision:
    """A received DEBUG_FLOAT_ARRAY "xrl" as a Decision; ValueError when it is not a valid one."""
    return Decision.from_message(msg)
