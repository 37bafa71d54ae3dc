"""What a decision carries beyond the 58 floats of its message: DEBUG_FLOAT_ARRAY "xrl+" (docs/interfaces.md).

The decision message is full (layout 5 uses all 58 floats). The pilot sends this companion just before
the decision it belongs to, with the same array_id (step mod 65536): the 80 % interval of the expected
steps per move (`steps_low`, `steps_high`) and the range noise it learnt in flight (value and 80 %
interval). A station or replay that misses it still explains the decision, without them.

    data[0]      version (2; version 1 has no data[20])
    data[1]      step
    data[2]      episode
    data[3:7]    steps_low per action (NaN: none)
    data[7:11]   steps_high per action (NaN: none)
    data[11:14]  learnt range sigma: value, low, high in metres (NaN: not learnt)
    data[14:20]  per pair (a, b) of PAIRS, the share of the simulated rollouts in which a finds the mailbox sooner
                 than b (NaN: none): how sure the estimate is of a "quicker" claim
    data[20]     the range noise (metres) the agent's belief weighed its readings with at this decision (NaN: the
                 contradiction count of an exact sensor, or no belief)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from protocol.actions import N_ACTIONS
from protocol.decision import N_FLOATS, array_name
from protocol.mavlink import mavlink

EXTENSION_NAME = "xrl+"
EXTENSION_VERSION = 2
READ_VERSIONS = (1, 2)
NAN4 = (math.nan,) * N_ACTIONS
PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
"""The action pairs of `steps_order`, in wire order."""
PAIRS_NAN = (math.nan,) * len(PAIRS)


def is_extension(msg: Any) -> bool:
    """True for a DEBUG_FLOAT_ARRAY named "xrl+"."""
    return array_name(msg) == EXTENSION_NAME


@dataclass(frozen=True)
class DecisionExtension:
    """The companion of the decision at (episode, step)."""

    step: int
    episode: int = 0
    steps_low: tuple[float, ...] = NAN4
    steps_high: tuple[float, ...] = NAN4
    range_sigma: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    steps_order: tuple[float, ...] = PAIRS_NAN
    """P(a finds sooner than b) for each (a, b) of PAIRS."""
    belief_noise: float = math.nan
    """The range noise the agent's likelihood belief weighed the readings with (NaN: the count filter)."""

    def order_matrix(self) -> tuple[tuple[float, ...], ...] | None:
        """The 4 x 4 P(row action finds sooner than column action), or None when not carried."""
        if any(math.isnan(v) for v in self.steps_order):
            return None
        m = [[0.5] * N_ACTIONS for _ in range(N_ACTIONS)]
        for (a, b), p in zip(PAIRS, self.steps_order):
            m[a][b], m[b][a] = p, 1.0 - p
        return tuple(tuple(row) for row in m)

    def __post_init__(self) -> None:
        for what, vals in (("steps_low", self.steps_low), ("steps_high", self.steps_high)):
            if len(vals) != N_ACTIONS or any(not math.isnan(v) and not (0 <= v < math.inf) for v in vals):
                raise ValueError(f"extension {what} must be {N_ACTIONS} numbers >= 0 or NaN, got {list(vals)!r}")
        if len(self.range_sigma) != 3 or any(not math.isnan(v) and not (0 <= v < math.inf) for v in self.range_sigma):
            raise ValueError(f"extension range sigma must be 3 numbers >= 0 or NaN, got {list(self.range_sigma)!r}")
        if len(self.steps_order) != len(PAIRS) or any(not math.isnan(v) and not 0 <= v <= 1 for v in self.steps_order):
            raise ValueError(f"extension steps order must be {len(PAIRS)} shares in [0, 1] or NaN, "
                             f"got {list(self.steps_order)!r}")
        if not math.isnan(self.belief_noise) and not 0 <= self.belief_noise < math.inf:
            raise ValueError(f"extension belief noise must be a number >= 0 or NaN, got {self.belief_noise!r}")

    def to_floats(self) -> list[float]:
        """The 58 floats of the message."""
        data = [0.0] * N_FLOATS
        data[0], data[1], data[2] = float(EXTENSION_VERSION), float(self.step), float(self.episode)
        data[3:7], data[7:11], data[11:14] = self.steps_low, self.steps_high, self.range_sigma
        data[14:20] = self.steps_order
        data[20] = self.belief_noise
        return [float(v) for v in data]

    def encode(self, mav: Any = None) -> Any:
        """The DEBUG_FLOAT_ARRAY message; `mav` is a MAVLink or mavfile, optional."""
        args = (0, EXTENSION_NAME.encode(), int(self.step) % 65536, self.to_floats())
        mav = getattr(mav, "mav", mav)
        return mav.debug_float_array_encode(*args) if mav is not None else mavlink.MAVLink_debug_float_array_message(*args)

    def send(self, mav: Any) -> None:
        """Send on a pymavlink connection (mavfile) or MAVLink object."""
        mav = getattr(mav, "mav", mav)
        mav.send(self.encode(mav))

    @classmethod
    def from_message(cls, msg: Any) -> DecisionExtension:
        """Decode a received "xrl+"; ValueError for anything else or a bad payload."""
        if not is_extension(msg):
            raise ValueError(f"not a decision extension: {msg.get_type()}")
        data = [float(v) for v in msg.data]
        if len(data) != N_FLOATS or data[0] not in READ_VERSIONS:
            raise ValueError(f"unsupported decision extension version {data[0] if data else None!r}")
        if not (data[1].is_integer() and data[2].is_integer() and data[1] >= 0 and data[2] >= 0):
            raise ValueError(f"decision extension step and episode must be whole numbers >= 0, got {data[1:3]!r}")
        return cls(int(data[1]), int(data[2]), tuple(data[3:7]), tuple(data[7:11]), tuple(data[11:14]),
                   tuple(min(max(v, 0.0), 1.0) if not math.isnan(v) else v for v in data[14:20]),
                   data[20] if data[0] >= 2 else math.nan)
