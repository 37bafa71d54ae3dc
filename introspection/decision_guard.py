"""The ranges of docs/interfaces.md that `protocol.decision` does not check yet, enforced before any explanation.

The fuzz campaign (docs/faults/fuzz.md) found decisions the decoder accepts although the
interface forbids them: a NaN or infinite position or range, a negative cell, distance bin,
episode or find count, a distance change outside -10..10, a previous action outside -1..3,
negative rollout candidates or training visits, expected steps below -1 (the decoder read any
negative as "none"). The live station and the replay both decode through `decode_decision`, so
they refuse the same decisions and their explanations stay identical.

These rules belong in `Decision.from_floats`; once they are there this module is one call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from protocol.actions import N_ACTIONS
from protocol.decision import (F_BOUNDS, F_ROLLOUT, I_CHANGE, I_DIST, I_EAST, I_EPISODE, I_FLAGS, I_FOUND, I_MOVES,
                               I_NORTH, I_PREV, I_RANGE, I_RO_CANDIDATES, I_RO_STEPS, I_VERSION, I_VISITS, I_X, I_Y,
                               N_FLOATS, NO_STEPS, Decision)

AT_LEAST_ZERO = ((I_EPISODE, "episode"), (I_X, "x cell"), (I_Y, "y cell"), (I_DIST, "distance bin"),
                 (I_FOUND, "mailboxes found"), (I_RANGE, "range"))
FINITE = ((I_NORTH, "north"), (I_EAST, "east"), (I_RANGE, "range"))


def check_floats(data: Sequence[float]) -> None:
    """ValueError naming the field when the 58 floats break a range of docs/interfaces.md the decoder misses."""
    if len(data) != N_FLOATS:
        return  # the decoder says so
    for i, what in FINITE:
        if not math.isfinite(data[i]):
            raise ValueError(f"decision {what} must be a finite number, got {data[i]!r}")
    for i, what in AT_LEAST_ZERO:
        if not data[i] >= 0:  # False for NaN too
            raise ValueError(f"decision {what} must be >= 0, got {data[i]!r}")
    if not -10 <= data[I_CHANGE] <= 10:
        raise ValueError(f"decision last distance change must lie in -10..10, got {data[I_CHANGE]!r}")
    if not -1 <= data[I_PREV] < N_ACTIONS:
        raise ValueError(f"decision previous action must be -1..{N_ACTIONS - 1}, got {data[I_PREV]!r}")
    if data[I_VERSION] < 2 or not math.isfinite(data[I_FLAGS]):
        return  # version 1 carries nothing further; bad flags are the decoder's to report
    if not data[I_MOVES] >= 0:
        raise ValueError(f"decision moves flown must be >= 0, got {data[I_MOVES]!r}")
    flags = int(data[I_FLAGS])
    if flags & F_ROLLOUT:
        steps = data[I_RO_STEPS]
        if not all(v == NO_STEPS or (math.isfinite(v) and v >= 0) for v in steps):
            raise ValueError(f"decision expected steps must be >= 0 or {NO_STEPS:g} (none), got {list(steps)!r}")
        if not data[I_RO_CANDIDATES] >= 0:
            raise ValueError(f"decision rollout candidates must be >= 0, got {data[I_RO_CANDIDATES]!r}")
    if flags & F_BOUNDS and not data[I_VISITS] >= 0:
        raise ValueError(f"decision training visits must be >= 0, got {data[I_VISITS]!r}")


def decode_decision(msg: Any) -> Decision:
    """A received DEBUG_FLOAT_ARRAY "xrl" as a Decision; ValueError when it is not a valid one."""
    check_floats(list(msg.data))
    return Decision.from_message(msg)
