"""What an explanation claims: the chosen move against each other move, on the measure where they differ.

Contrastive explanations compare the fact with its foil on their expected consequences (van der Waa
et al. 2018). Two consequences are estimated per move: the chance to find the mailbox in time and the
expected steps to the find. Moves are compared on success first; where success is about equal within
the estimate's uncertainty (`Estimate.about_equal`), on the expected steps, and a difference under
`STEP_MARGIN` steps is no difference. Every order the text states is a `Claim` a machine can check
against what then happened (`xdrone fidelity` scores them); "as quick" and "about as good" claim no
order. A chosen move that another move beats on either measure is *flagged*.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from protocol.actions import ACTIONS, N_ACTIONS

STEP_MARGIN = 1.0
"""Expected steps closer than this are "as quick": the estimate rarely resolves a smaller difference."""
ORDER_CONFIDENCE = 0.65
"""Where outcomes are random, a move is "quicker" only if it finds sooner in at least this share of the paired
simulated outcomes (`Estimate.steps_order`): a mean 2 steps lower says little when the outcomes spread over 30.
Measured in flight against a truth that can resolve the order (`xdrone fidelity --flight`, range noise 0.5 m,
two seeds of 4 flights): at 0.65, 91-94 % of decisions claim an order and 96.9-97.3 % of the claims hold; at
0.8, 63-65 % claim one, no more precisely (97.5-98.8 %). The share is a pairwise win rate, so it is stricter
than the claim it guards (a lower mean), which is why a share of 0.65 already makes the claim safe."""
SUCCESS, STEPS = "success", "steps"
MEASURES = (SUCCESS, STEPS)


@dataclass(frozen=True)
class Claim:
    """"`better` beats `worse` on `measure` by `difference`" (success in probability, steps in steps)."""

    better: str
    worse: str
    measure: str
    difference: float
    stderr: float | None = None
    """Standard error of the difference, where the estimate has one."""

    def as_dict(self) -> dict[str, Any]:
        """The JSON form of a decision record's claim."""
        return {"better": self.better, "worse": self.worse, "measure": self.measure,
                "difference": round(self.difference, 4),
                "stderr": None if self.stderr is None else round(self.stderr, 4)}


@dataclass(frozen=True)
class Comparison:
    """The chosen move against one other: on which measure and which way (">" chosen better, "~", "<")."""

    other: int
    measure: str
    relation: str
    difference: float
    stderr: float | None


def _finite(x: float) -> bool:
    return x is not None and math.isfinite(x)


def steps_stderr(est, a: int) -> float | None:
    """Standard error of move a's expected steps, where the estimate carries one."""
    spread = getattr(est, "steps_spread", None)
    return float(spread[a]) if spread is not None and _finite(spread[a]) else None


def compare(est, c: int, o: int) -> Comparison:
    """Move c against move o: success where it differs honestly, else expected steps, else about equal."""
    pc, po = float(est.success[c]), float(est.success[o])
    if not est.about_equal(c, o):
        return Comparison(o, SUCCESS, ">" if pc > po else "<", abs(pc - po),
                          float(math.hypot(est.spread[c], est.spread[o])))
    sc, so = float(est.steps[c]), float(est.steps[o])
    if _finite(sc) and _finite(so):
        ec, eo = steps_stderr(est, c), steps_stderr(est, o)
        err = None if ec is None or eo is None else float(math.hypot(ec, eo))
        margin = max(STEP_MARGIN, 2.0 * err) if err is not None else STEP_MARGIN
        rel = "~" if abs(sc - so) < margin else ">" if sc < so else "<"
        order = getattr(est, "steps_order", None)
        if rel != "~" and order is not None:
            sure = order[c][o] if rel == ">" else order[o][c]
            rel = rel if sure >= ORDER_CONFIDENCE else "~"
        return Comparison(o, STEPS, rel, abs(sc - so), err)
    return Comparison(o, SUCCESS, "~", abs(pc - po), float(math.hypot(est.spread[c], est.spread[o])))


def best_other(est, c: int) -> int:
    """The best alternative: the highest success, and among moves about as likely, the quickest."""
    others = [i for i in range(N_ACTIONS) if i != c]
    top = max(others, key=lambda i: (est.success[i], -i))
    pool = [i for i in others if i == top or est.about_equal(i, top)]
    return min(pool, key=lambda i: (float(est.steps[i]) if _finite(est.steps[i]) else math.inf, -est.success[i], i))


@dataclass(frozen=True)
class Contrast:
    """The chosen move against every other move, best alternative first."""

    chosen: int
    comparisons: tuple[Comparison, ...]

    @property
    def best(self) -> Comparison:
        """The comparison with the best alternative."""
        return self.comparisons[0]

    @property
    def claims(self) -> tuple[Claim, ...]:
        """Every order the explanation states, as checkable claims."""
        out = []
        for k in self.comparisons:
            if k.relation == "~":
                continue
            me, other = ACTIONS[self.chosen], ACTIONS[k.other]
            better, worse = (me, other) if k.relation == ">" else (other, me)
            out.append(Claim(better, worse, k.measure, k.difference, k.stderr))
        return tuple(out)

    @property
    def beaten_by(self) -> tuple[Comparison, ...]:
        """The moves that beat the chosen one on either measure (by the estimate itself)."""
        return tuple(k for k in self.comparisons if k.relation == "<")

    @property
    def flagged(self) -> bool:
        """Another move beats the chosen one clearly: the explanation says so and the console counts it."""
        return bool(self.beaten_by)


def contrast(est, chosen: int) -> Contrast:
    """Compare the chosen move with every other move, the best alternative first, then in action order."""
    o = best_other(est, chosen)
    rest = [i for i in range(N_ACTIONS) if i not in (chosen, o)]
    return Contrast(chosen, tuple(compare(est, chosen, i) for i in [o, *rest]))
