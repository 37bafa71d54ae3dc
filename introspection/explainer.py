"""The decision-processing core shared by the live station, the replay and `xdrone why`.

decision -> the chosen success estimator (`introspection.estimators`, the `rollout` by default)
-> texts and the claims they make (`introspection.contrast`). The paper's per-state history is kept
for every decision whatever the method, so its figure (the paper's normalised Q-value) stands beside
the shown one in the console and the records, and old logs (layout 1, no carried estimates) fall
back to it. Seconds per move come from the decisions' own simulated timestamps. The live station and the replay both feed decoded decisions, in arrival order, through one
`Explainer`, so their explanations cannot diverge.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

from introspection.contrast import Claim, Contrast, contrast
from introspection.estimators import DEFAULT, Estimate, check_method, make_estimator
from introspection.estimators.paper import PaperEstimator
from introspection.sentences import (explain_all, explain_why_not, honest_all, honest_short, honest_short_why_not,
                                     honest_why_not, short_choice, short_why_not)
from protocol.actions import ACTIONS, P_COLUMNS, Q_COLUMNS, action_columns
from protocol.decision import Decision
from protocol.decision_extension import DecisionExtension
from protocol.mailbox_posterior import RANGE_SIGMA_M, Belief, ReadingRun, belief_of

NO_SPREAD_NOTE = " All Q-values seen at this state so far are equal, so no move is preferred yet."
END_PREFIX = "search ended at step "
"""How the pilot's closing STATUSTEXT begins ("search ended at step 399: the battery failsafe is ...")."""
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

    seconds_per_move: float | None = None
    """Simulated seconds per move flown so far (None before the second decision)."""
    belief: Belief | None = None
    """Where the readings since the last find put the mailbox (the posterior the rollout estimate weighs)."""
    extension: DecisionExtension | None = None
    """The decision's companion message, when it came: the steps' 80 % intervals, the learnt range noise."""

    @cached_property
    def contrast(self) -> Contrast | None:
        """The chosen move against every other (computed once; None for the paper's method, which claims no order)."""
        if self.estimate is None or self.method == "paper":
            return None
        return contrast(self.estimate, self.decision.action)

    @property
    def claims(self) -> tuple[Claim, ...]:
        """Every order the text states, as checkable claims (none for the paper's method)."""
        return self.contrast.claims if self.contrast is not None else ()

    @property
    def flagged(self) -> bool:
        """Another move beats the chosen one clearly on success or expected steps, by this estimate."""
        return self.contrast is not None and self.contrast.flagged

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
        ext = self.extension
        row.update(zip(LOW_COLUMNS, ext.steps_low if ext else (math.nan,) * len(ACTIONS)))
        row.update(zip(HIGH_COLUMNS, ext.steps_high if ext else (math.nan,) * len(ACTIONS)))
        row["range_sigma_learnt"] = ext.range_sigma[0] if ext else math.nan
        row.update(zip(PAPER_COLUMNS, self.paper or (math.nan,) * len(ACTIONS)))
        row.update({"method": self.method, "sigma": d.sigma, "seconds_per_move": self.seconds_per_move,
                    "flagged": self.flagged, "claims": [c.as_dict() for c in self.claims],
                    "belief": self.belief.words() if self.belief else "",
                    "degenerate": self.degenerate, "short": self.short, "long": self.long})
        return row


STEP_COLUMNS = action_columns("steps")
LOW_COLUMNS, HIGH_COLUMNS = action_columns("steps_low"), action_columns("steps_high")
"""The 80 % interval of the steps to the find per action (the decision's companion message)."""
PAPER_COLUMNS = action_columns("paper_q_norm")
"""Record columns of the paper's figure (its normalised Q-value as a success probability), beside the shown one."""


def claims_json(row: dict[str, Any]) -> str:
    """A record's claims as one JSON string (a CSV cell)."""
    return json.dumps(row["claims"], separators=(",", ":"))


class Explainer:
    """The chosen estimator, the paper's per-state histories for each pilot, and the texts of each decision."""

    def __init__(self, b: float | None = None, method: str = DEFAULT) -> None:
        self.b = b
        self.method = check_method(method)
        self.paper = PaperEstimator(b)
        self.estimator = self.paper if self.method == "paper" else make_estimator(self.method)
        self._clock: dict[Source, tuple[int, int, int]] = {}
        """Per pilot: (episode, step, time_usec) of its last decision."""
        self._pace: dict[Source, tuple[float, int]] = {}
        """Per pilot: (simulated seconds, moves) between consecutive decisions so far."""
        self.explained = 0
        self.flagged = 0
        """Decisions explained and flagged so far, for the closing text."""
        self._extensions: dict[tuple[Source, int, int], DecisionExtension] = {}
        """Companions received before their decisions, by (pilot, episode, step)."""
        self._readings: dict[Source, ReadingRun] = {}
        """Per pilot: the readings since the start or the last find."""

    def _belief(self, decision: Decision, source: Source, range_sigma: float | None = None) -> Belief:
        """Where the readings since this pilot's last find (or episode start) put the mailbox."""
        run = self._readings.setdefault(source, ReadingRun())
        readings = run.add(decision)
        return belief_of(readings, range_sigma=RANGE_SIGMA_M if range_sigma is None else range_sigma, run=run)[0]

    def _seconds_per_move(self, decision: Decision, source: Source) -> float | None:
        """Mean simulated seconds between consecutive decisions of this pilot (None until two were seen)."""
        last = self._clock.get(source)
        self._clock[source] = (decision.episode, decision.step, decision.time_usec)
        total, moves = self._pace.get(source, (0.0, 0))
        if last is not None and decision.time_usec > last[2] and decision.step > last[1]:
            # a restart or a new episode has a gap that is no move; only consecutive steps count
            if decision.step - last[1] == 1:
                total, moves = total + (decision.time_usec - last[2]) / 1e6, moves + 1
                self._pace[source] = (total, moves)
        if decision.seconds_per_move > 0:  # carried (layout 5); 0 = not known, as in older logs
            return float(decision.seconds_per_move)
        return total / moves if moves else None

    def note_extension(self, ext: DecisionExtension, source: Source = (0, 0)) -> None:
        """Keep a decision's companion until its decision comes (the pilot sends it just before)."""
        self._extensions[(source, ext.episode, ext.step)] = ext
        if len(self._extensions) > 64:  # companions whose decision was lost: forget the oldest
            self._extensions.pop(next(iter(self._extensions)))

    def closing(self, pilot_text: str) -> str | None:
        """The station's last text when a pilot says its search ended (None for any other text)."""
        if not pilot_text.startswith(END_PREFIX):
            return None
        flagged = (f" Flagged: {self.flagged} of {self.explained} decisions (another move clearly better)."
                   if self.method != "paper" else "")
        return f"S{pilot_text[1:].rstrip('.')}.{flagged}"

    def explain(self, decision: Decision, source: Source = (0, 0)) -> Explanation:
        """Record the decision's Q-values in its state's history and explain it with the chosen method."""
        e = self._explain(decision, source)
        self.explained += 1
        self.flagged += int(e.flagged)
        return e

    def _explain(self, decision: Decision, source: Source) -> Explanation:
        paper = self.paper.estimate(decision, source)
        pace = self._seconds_per_move(decision, source)
        ext = self._extensions.pop((source, decision.episode, decision.step), None)
        # the posterior the pilot's estimate used: its learnt range noise (the interval's top), else the default
        carried = ext.range_sigma if ext is not None else (math.nan,) * 3
        learnt = max(carried[0], carried[2]) if all(map(math.isfinite, carried)) else None
        belief = self._belief(decision, source, learnt)
        if self.method == "paper":  # exactly the paper's text; the belief is shown on the map only
            return replace(self._paper_explanation(decision, source, paper, pace, belief), extension=ext)
        est = self.estimator.estimate(decision)
        if est is None:
            e = self._paper_explanation(decision, source, paper, pace, belief)
            return Explanation(decision, source, e.probabilities, e.degenerate, e.short,
                               e.long + FALLBACK_NOTE.format(method=self.method), "paper", paper, e.probabilities,
                               pace, belief, ext)
        c = decision.action
        order = ext.order_matrix() if ext is not None else None
        if order is not None:
            est = replace(est, steps_order=order)
        interval = (ext.steps_low[c], ext.steps_high[c]) if ext is not None else None
        long = honest_all(est, c, step=decision.step, seconds_per_move=pace, interval=interval)
        long += f" The readings put the mailbox {belief.words()}."
        return Explanation(decision, source, tuple(est.success), est.degenerate,
                           honest_short(est, c, step=decision.step), long, self.method, est,
                           tuple(paper.success), pace, belief, ext)

    def _paper_explanation(self, decision: Decision, source: Source, paper: Estimate,
                           pace: float | None = None, belief: Belief | None = None) -> Explanation:
        probs = tuple(paper.success)
        long = explain_all(probs, decision.action, step=decision.step) + (NO_SPREAD_NOTE if paper.degenerate else "")
        return Explanation(decision, source, probs, paper.degenerate,
                           short_choice(probs, decision.action, step=decision.step), long, "paper", paper, probs, pace,
                           belief)

    def explain_message(self, msg: Any) -> Explanation:
        """Decode a DEBUG_FLOAT_ARRAY "xrl" and explain it; ValueError for a bad decision."""
        return self.explain(Decision.from_message(msg), (msg.get_srcSystem(), msg.get_srcComponent()))
