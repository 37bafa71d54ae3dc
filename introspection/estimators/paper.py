"""`paper`: the paper's eq. 2 on eq. 3, each state's Q extremes from the history within this run.

Exactly the method of Schroeter et al. (2022), kept for reproduction and comparison. On a
state seen once (every state of a flight) the extremes are the four current Q-values, so the
best action reads 1 - sigma and the worst 0, whatever the agent's real chances.
"""

from __future__ import annotations

from introspection.estimators.base import Estimate
from introspection.normalize import HistoryNormalizer
from protocol.decision import Decision


class PaperEstimator:
    """Per-state history normalisation within the run (one history per task, mode, R_M, sigma)."""

    name = "paper"
    summary = "the paper's eq. 2 + eq. 3, Q extremes from this run's history"

    def __init__(self, b: float | None = None) -> None:
        self.b = b
        self._trackers: dict[tuple, HistoryNormalizer] = {}

    def reset(self) -> None:
        """Forget every state's history."""
        self._trackers.clear()

    def tracker(self, decision: Decision, source: tuple = (0, 0)) -> HistoryNormalizer:
        """The history of this pilot, task and observation mode (states of different agents differ)."""
        # sigma is not part of the key: in flight it is re-estimated every step, and eq. 2 is
        # (1 - sigma) times its value at sigma = 0, so one history serves every sigma.
        key = (source, decision.task, decision.obs_mode, decision.r_max)
        tracker = self._trackers.get(key)
        if tracker is None:
            tracker = self._trackers[key] = HistoryNormalizer(decision.r_max, 0.0, self.b)
        return tracker

    def estimate(self, decision: Decision, source: tuple = (0, 0)) -> Estimate:
        """Record the decision's Q-values in its state's history and transform them."""
        tracker = self.tracker(decision, source)
        probs = tracker.observe(decision.state_key, decision.q) * (1.0 - decision.sigma)
        return Estimate(tuple(float(p) for p in probs), degenerate=tracker.degenerate(decision.state_key))
