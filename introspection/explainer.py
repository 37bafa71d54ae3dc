"""The decision-processing core shared by the live station, the replay and `xdrone why`.

decision -> per-state history normalisation -> success probabilities -> texts. The live station
and the replay both feed decoded decisions, in arrival order, through one `Explainer`, so their
explanations cannot diverge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from introspection.normalize import HistoryNormalizer
from introspection.sentences import explain_all, explain_why_not, short_choice, short_why_not
from protocol.actions import ACTIONS, P_COLUMNS, Q_COLUMNS, action_columns
from protocol.decision import Decision

NO_SPREAD_NOTE = " All Q-values seen at this state so far are equal, so no move is preferred yet."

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

    @property
    def texts(self) -> tuple[str, str]:
        """The STATUSTEXTs in the order the station sends them: short form, then the long text."""
        return (self.short, self.long)

    def named_values(self) -> list[tuple[str, float]]:
        """(name, value) of the NAMED_VALUE_FLOAT per action."""
        return list(zip(VALUE_NAMES, self.probabilities))

    def why_not(self, instead: int | str) -> tuple[str, str]:
        """(short, long) counterfactual answers to "why not <instead>?" for this decision."""
        d = self.decision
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
        row.update({"degenerate": self.degenerate, "short": self.short, "long": self.long})
        return row


class Explainer:
    """Per-state histories for each pilot and task, and the texts of each decision."""

    def __init__(self, b: float | None = None) -> None:
        self.b = b
        self._trackers: dict[tuple, HistoryNormalizer] = {}

    def tracker(self, decision: Decision, source: Source) -> HistoryNormalizer:
        """The history normaliser of this pilot, task and observation mode (created on first use)."""
        # One history per agent and task: states of different tasks or agents are different states.
        key = (source, decision.task, decision.obs_mode, decision.r_max, decision.sigma)
        tracker = self._trackers.get(key)
        if tracker is None:
            tracker = self._trackers[key] = HistoryNormalizer(decision.r_max, decision.sigma, self.b)
        return tracker

    def explain(self, decision: Decision, source: Source = (0, 0)) -> Explanation:
        """Record the decision's Q-values in its state's history and explain it."""
        tracker = self.tracker(decision, source)
        probs = tuple(float(p) for p in tracker.observe(decision.state_key, decision.q))
        degenerate = tracker.degenerate(decision.state_key)
        long = explain_all(probs, decision.action, step=decision.step) + (NO_SPREAD_NOTE if degenerate else "")
        return Explanation(decision, source, probs, degenerate,
                           short_choice(probs, decision.action, step=decision.step), long)

    def explain_message(self, msg: Any) -> Explanation:
        """Decode a DEBUG_FLOAT_ARRAY "xrl" and explain it; ValueError for a bad decision."""
        return self.explain(Decision.from_message(msg), (msg.get_srcSystem(), msg.get_srcComponent()))
