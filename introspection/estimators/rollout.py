"""`rollout`, the default: the agent's own greedy policy simulated from where the drone is.

For each action, the pilot simulates that move and then the agent's greedy policy in the grid
world, for every mailbox position the range readings since the last find still allow (weighted
by how well each explains them), with the steps left and the move-failure rate sigma measured
in flight (`learner.estimates.rollout_estimate`). The share of simulated finds is the success estimate,
the mean steps of those finds the expected steps, and the sampling error the spread. It is
checked against Monte-Carlo outcomes by `xdrone fidelity`; nothing is fitted, so no test
state is ever a calibration state.
"""

from __future__ import annotations

from introspection.estimators.base import Estimate
from protocol.decision import Decision


class RolloutEstimator:
    """Reads the simulated success, steps and spread carried in the decision."""

    name = "rollout"
    summary = "simulated outcomes of the agent's own policy over the mailbox positions the readings allow"

    def reset(self) -> None:
        """Nothing is learnt within a run."""

    def estimate(self, decision: Decision) -> Estimate | None:
        """The carried simulation results, or None if the decision has none."""
        e = decision.estimates
        if e.rollout_success is None:
            return None
        return Estimate(tuple(e.rollout_success), tuple(e.rollout_steps), tuple(e.rollout_spread))
