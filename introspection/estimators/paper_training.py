"""`paper-training`: eq. 2 on eq. 3 with each state's Q extremes from the agent's training.

For an agent that has finished training, "all Q-values observed at that state" is its
training history: the pilot looks the state up in the table recorded during training
(`estimators.npz`) and sends the extremes in the decision. The current Q-values widen them
where they fall outside (the final network was never evaluated at the state after its last
visit). A state never visited in training gets the extremes over all states, flagged.
"""

from __future__ import annotations

import numpy as np

from introspection.estimators.base import Estimate
from introspection.normalize import normalize_q
from introspection.transform import success_probability
from protocol.decision import Decision


class PaperTrainingEstimator:
    """Eq. 3 with training-history extremes carried in the decision."""

    name = "paper-training"
    summary = "the paper's eq. 2 + eq. 3, Q extremes from the agent's training history"

    def __init__(self, b: float | None = None) -> None:
        self.b = b

    def reset(self) -> None:
        """Nothing is learnt within a run."""

    def estimate(self, decision: Decision) -> Estimate | None:
        """Normalise with the carried training extremes, widened by the current Q-values."""
        bounds = decision.estimates.q_bounds
        if bounds is None:
            return None
        q = np.asarray(decision.q, dtype=float)
        lo, hi = min(bounds[0], q.min()), max(bounds[1], q.max())
        qn = normalize_q(q, lo, hi, decision.r_max, self.b)
        probs = success_probability(qn, decision.r_max, decision.sigma)
        return Estimate(tuple(float(p) for p in probs), degenerate=hi == lo)
