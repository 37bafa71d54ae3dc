"""`learned` (Cruz et al., 2021): a success network P(s, a) trained by TD alongside Q, evaluated by the pilot."""

from __future__ import annotations

from introspection.estimators.base import Estimate
from protocol.decision import Decision


class LearnedEstimator:
    """Reads the success network's output carried in the decision."""

    name = "learned"
    summary = "a success network trained by TD on the replay buffer beside Q (Cruz et al. 2021)"

    def reset(self) -> None:
        """Nothing is learnt within a run."""

    def estimate(self, decision: Decision) -> Estimate | None:
        """The carried P(s, a), or None if the decision has none."""
        p = decision.estimates.learned
        return None if p is None else Estimate(tuple(float(v) for v in p))
