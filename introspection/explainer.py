"""The decision-processing core shared by the live station, the replay and `xdrone why`.

decision -> the chosen success estimator (`introspection.estimators`, the `rollout` by default)
-> texts. The paper's per-state history is kept for every decision whatever the method, so its
figure can stand beside the shown one and old logs (layout 1, no carried estimates) fall back to
it. The live station and the replay both feed decoded decisions, in arrival order, through one
`Explainer`, so their explanations cannot diverge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from introspection.estimators import DEFAULT, Estimate, check_method, make_estimator
from introspection.estimators.paper import PaperEstimator
from introspection.sentences import (explain_all, explain_why_not, honest_all, honest_short, honest_short_why_not,
                                     honest_why_not, relation, runner_up, short_choice, short_why_not)
from protocol.actions import ACTIONS, P_COLUMNS, Q_COLUMNS, action_columns
from protocol.decision import Decision

NO_SPREAD_NOTE = " All Q-values seen at this state so far are equal, so no move is preferred yet."
FALLBACK_NOTE = " (This decision carries no {method} estimate: the paper's method is shown.)"

VALUE_NAMES = action_columns("P")
"""NAMED_VALUE_FLOAT names of the probabilities, in action order."""

Source = tuple[int, int]
"""(sysid, compid) of the pilot that sent a decision."""


def value_name(action: int) -> str:
    """NAMED_VALUE_FLOAT name of an action's probability: "P_left" ... "P_backward" (<= 10 chars)."""
    return VALUE_NAMES[action]


@dataclass(frozen=True)
class Explanation:
    """What the station says about one decision."""

    decision: Decision
    source: Source
    probabilities: tuple[float, ...]
    degenerate: bool
    short: str
    long: str
    method: str = "paper"
    """The estimator whose numbers are shown (the paper's when the asked one had nothing)."""
    estimate: Estimate | None = None
    paper: tuple[float, ...] | None = None
    """The paper method's probabilities for the same decision, for comparison."""

    @property
    def texts(self) -> tuple[str, str]:
        """The STATUSTEXTs in the order the station sends them: short form, then the long text."""
        return (self.short, self.long)

    @property
    def steps(self) -> tuple[float, ...]:
        """Expected steps to the find per action (NaN where the method has none)."""
        return tuple(self.estimate.steps) if self.estimate is not None else (float("nan"),) * len(ACTIONS)

    @property
    def chosen_not_best(self) -> bool:
        """The agent's move has a clearly lower estimate than another move (an insight, counted by the console)."""
        if self.estimate is None:
            return False
        c = self.decision.action
        return relation(self.estimate, c, runner_up(self.estimate.success, c)) == "<"

    def named_values(self) -> list[tuple[str, float]]:
        """(name, value) of the NAMED_VALUE_FLOAT per action."""
        return list(zip(VALUE_NAMES, self.probabilities))

    def why_not(self, instead: int | str) -> tuple[str, str]:
        """(short, long) counterfactual answers to "why not <instead>?" for this decision."""
        d = self.decision
        if self.method != "paper" and self.estimate is not None:
            return (honest_short_why_not(self.estimate, d.action, instead, step=d.step),
                    honest_why_not(self.estimate, d.action, instead))
        return (short_why_not(self.probabilities, d.action, instead, step=d.step),
                explain_why_not(self.probabilities, d.action, instead))

    def as_row(self) -> dict[str, Any]:
        """A flat record for CSV/JSON output."""
        d = self.decision
        row: dict[str, Any] = {
            "sysid": self.source[0], "compid": self.source[1], "time_usec": d.time_usec,
            "task": d.task_name, "episode": d.episode, "step": d.step, "action": ACTIONS[d.action],
            "state": list(d.state_key), "north": d.north, "east": d.east, "range_m": d.range_m, "found": d.found,
        }
        row.update(zip(Q_COLUMNS, d.q))
        row.update(zip(P_COLUMNS, self.probabilities))
        row.update(zip(STEP_COLUMNS, self.steps))
        row.update({"method": self.method, "sigma": d.sigma, "chosen_not_best": self.chosen_not_best,
                    "degenerate": self.degenerate, "short": self.short, "long": self.long})
        return row


STEP_COLUMNS = action_columns("steps")


class Explainer:
    """The chosen estimator, the paper's per-state histories for each pilot, and the texts of each decision."""

    def __init__(self, b: float | None = None, method: str = DEFAULT) -> None:
        self.b = b
        self.method = check_method(method)
        self.paper = PaperEstimator(b)
        self.estimator = self.paper if self.method == "paper" else make_estimator(self.method)

    def explain(self, decision: Decision, source: Source = (0, 0)) -> Explanation:
        """Record the decision's Q-values in its state's history and explain it with the chosen method."""
        paper = self.paper.estimate(decision, source)
        if self.method == "paper":
            return self._paper_explanation(decision, source, paper)
        est = self.estimator.estimate(decision)
        if est is None:
            e = self._paper_explanation(decision, source, paper)
            return Explanation(decision, source, e.probabilities, e.degenerate, e.short,
                               e.long + FALLBACK_NOTE.format(method=self.method), "paper", paper, e.probabilities)
        beside = None
        if any(abs(a - b) >= 0.005 for a, b in zip(paper.success, est.success)):
            beside = ("paper's", paper.success)
        long = honest_all(est, decision.action, step=decision.step, beside=beside)
        return Explanation(decision, source, tuple(est.success), est.degenerate,
                           honest_short(est, decision.action, step=decision.step), long, self.method, est,
                           tuple(paper.success))

    def _paper_explanation(self, decision: Decision, source: Source, paper: Estimate) -> Explanation:
        probs = tuple(paper.success)
        long = explain_all(probs, decision.action, step=decision.step) + (NO_SPREAD_NOTE if paper.degenerate else "")
        return Explanation(decision, source, probs, paper.degenerate,
                           short_choice(probs, decision.action, step=decision.step), long, "paper", paper, probs)

    def explain_message(self, msg: Any) -> Explanation:
        """Decode a DEBUG_FLOAT_ARRAY "xrl" and explain it; ValueError for a bad decision."""
        return self.explain(Decision.from_message(msg), (msg.get_srcSystem(), msg.get_srcComponent()))
