"""One interface for every success estimator, as scikit-learn has one for its estimators.

An estimator turns one decision (as it travels in the decision message) into a success
probability per action, optionally the expected steps to the find and a standard error. It
never needs the model: what an estimator needs from the agent's network or training is
computed by the pilot and carried in the message (`protocol.decision.Estimates`), so a replay
regenerates the live numbers from the log alone. `estimate` returns None when the decision does
not carry what this estimator needs (an old log, a model trained without the recorder).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from protocol.decision import Decision

EQUAL_MARGIN = 0.02
"""Two actions whose estimates differ by less than this (or than their combined uncertainty) are "about equal"."""


@dataclass(frozen=True)
class Estimate:
    """Success probability per action, expected steps to the find (NaN unknown), standard error."""

    success: tuple[float, ...]
    steps: tuple[float, ...] = field(default=(float("nan"),) * 4)
    spread: tuple[float, ...] = field(default=(0.0,) * 4)
    degenerate: bool = False
    """The estimator cannot tell the actions apart at all here (e.g. eq. 3 with no spread seen yet)."""
    steps_order: tuple[tuple[float, ...], ...] | None = None
    """4 x 4, where known: P(row action finds the mailbox sooner than column action) over the simulated outcomes."""

    def __post_init__(self) -> None:
        p = np.asarray(self.success, dtype=float)
        if p.shape != (4,) or not np.all(np.isfinite(p)) or p.min() < 0 or p.max() > 1:
            raise ValueError(f"success estimates must be 4 probabilities in [0, 1], got {list(self.success)!r}")

    def about_equal(self, a: int, b: int) -> bool:
        """True when actions a and b cannot honestly be ordered by this estimate."""
        gap = abs(self.success[a] - self.success[b])
        return gap < max(EQUAL_MARGIN, 2.0 * float(np.hypot(self.spread[a], self.spread[b])))


@runtime_checkable
class SuccessEstimator(Protocol):
    """What the station, the replay, `xdrone why` and the fidelity audit need of an estimator."""

    name: str
    summary: str

    def estimate(self, decision: Decision) -> Estimate | None:
        """The estimate for one decision, or None if the decision does not carry what it needs."""

    def reset(self) -> None:
        """Forget what was learnt within a run (histories); a fresh run starts from here."""
