"""`memory` (Cruz et al., 2021): the share of training visits of (state, action) followed by a find.

Counted during training (`learner.dqn.training_estimates`) and carried in the decision. A pair
never visited in training reads the training's overall success rate. Memory: one row of 4 visit
and 4 success counts per state seen in training (int32), plus its key (int16).
"""

from __future__ import annotations

from introspection.estimators.base import Estimate
from protocol.decision import Decision


class MemoryEstimator:
    """Reads the visit-memory shares the pilot looked up for this state."""

    name = "memory"
    summary = "share of training visits of (state, action) followed by a find (Cruz et al. 2021)"

    def reset(self) -> None:
        """Nothing is learnt within a run."""

    def estimate(self, decision: Decision) -> Estimate | None:
        """The carried shares, or None if the decision has none."""
        m = decision.estimates.memory
        return None if m is None else Estimate(tuple(float(v) for v in m))
