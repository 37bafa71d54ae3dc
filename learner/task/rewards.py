"""The paper's two reward functions, a documented variant, and R_M derived from each.

Rewards are data (`RewardSpec`) selected by name (`REWARDS`); a task's default is the paper's
reward of the same name, so everything that does not ask for another reward runs the paper.
Variant `non-episodic-away`: the paper's non-episodic reward with -1 for a step away, as its
episodic task has. The paper's non-episodic reward pays +1 for a step closer and nothing for a
step away, so flying back and forth earns +1 every two steps forever and an agent learns to farm
it instead of finding (the shipped paper-reward agent finds about 0.2 mailboxes per 1000 steps);
with -1 for a step away an oscillation earns nothing and only finds pay.

How the cases combine on one step (the paper lists them without saying):
the terms are added. Every step pays `step` (episodic: -0.1). A move out of the square is
refused (the drone stays), pays `outside` (-100) and no distance term. Otherwise the step
pays `closer` (+1) when the distance decreased and `farther` (episodic: -1) when it
increased, nothing when it is unchanged. A find pays `found` (+100) on top; a find always
counts as "closer" (the range to the searched mailbox fell below the found radius, and in the
non-episodic task the range reported afterwards is already to the new mailbox). The step
that reaches the time limit without a find pays `time_limit` (-100) on top.
So an episodic find pays -0.1 + 1 + 100 = 100.9 and a non-episodic find 1 + 100 = 101.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from typing import NamedTuple

import numpy as np


@dataclass(frozen=True)
class RewardSpec:
    """The reward terms of one task."""

    step: float
    time_limit: float
    outside: float
    closer: float
    farther: float
    found: float
    task: str = "episodic"
    """The task this reward is defined for."""
    about: str = ""
    """Where it comes from, in one line."""


class StepOutcome(NamedTuple):
    """What happened on one step, as far as the reward is concerned (a named tuple: one is made on every step)."""

    refused: bool = False
    closer: bool = False
    farther: bool = False
    found: bool = False
    time_limit: bool = False


EPISODIC = RewardSpec(step=-0.1, time_limit=-100.0, outside=-100.0, closer=1.0, farther=-1.0, found=100.0,
                      task="episodic", about="the paper's episodic reward")
NON_EPISODIC = RewardSpec(step=0.0, time_limit=0.0, outside=-100.0, closer=1.0, farther=0.0, found=100.0,
                          task="non-episodic", about="the paper's non-episodic reward")
NON_EPISODIC_AWAY = RewardSpec(step=0.0, time_limit=0.0, outside=-100.0, closer=1.0, farther=-1.0, found=100.0,
                               task="non-episodic",
                               about="the paper's non-episodic reward with -1 for a step away (no farming)")
REWARDS: dict[str, RewardSpec] = {"episodic": EPISODIC, "non-episodic": NON_EPISODIC,
                                  "non-episodic-away": NON_EPISODIC_AWAY}
"""Every reward by name; the paper's two are named after their tasks (each task's default)."""


def check_reward(task: str, reward: str | None = None) -> str:
    """The reward's name (the task's paper reward when None); refuses unknown names and other tasks' rewards."""
    name = task if reward is None else reward
    if name not in REWARDS:
        raise ValueError(f"unknown reward {name!r}; choose one of {', '.join(REWARDS)}")
    if REWARDS[name].task != task:
        raise ValueError(f"reward {name!r} is defined for the {REWARDS[name].task} task, not {task}")
    return name


def outcome(refused, range_before, range_after, found, time_limit=False) -> StepOutcome:
    """Classify a step from the ranges before and after the move (plain values for one step, or numpy columns
    for a batch of them: the same rule, written for each because numpy on a scalar costs more than the rule)."""
    if isinstance(refused, np.ndarray):
        moved = ~refused
        closer = (found | (range_after < range_before)) & moved
        farther = ~closer & (range_after > range_before) & moved
        return StepOutcome(refused, closer, farther, found, time_limit & ~found)
    if refused:
        return StepOutcome(True, False, False, False, time_limit)
    closer = found or range_after < range_before
    return StepOutcome(False, closer, not closer and range_after > range_before, found, time_limit and not found)


def step_reward(spec: RewardSpec, o: StepOutcome):
    """The reward of one step: the sum of the terms that apply (see the module docstring), in this order; a term
    that does not apply adds a zero, which leaves the sum's bits as they are. `spec` may hold one column per agent
    (`stacked`), `o` columns of outcomes."""
    return (spec.step + spec.outside * o.refused + spec.closer * o.closer + spec.farther * o.farther
            + spec.found * o.found + spec.time_limit * o.time_limit)


def stacked(specs: list[RewardSpec]) -> RewardSpec:
    """The rewards of several agents as one spec of (agents,) columns, for `step_reward` on a batch."""
    cols = {name: np.array([getattr(s, name) for s in specs], dtype=np.float64)
            for name in ("step", "time_limit", "outside", "closer", "farther", "found")}
    return RewardSpec(**cols, task="", about="stacked")


def feasible_outcomes() -> list[StepOutcome]:
    """Every step outcome that can happen (a find implies a non-refused, closer move)."""
    out = []
    for refused, closer, farther, found, tl in product((False, True), repeat=5):
        if (closer and farther) or (refused and (closer or farther or found)) or (found and not closer) \
                or (found and tl):
            continue
        out.append(StepOutcome(refused, closer, farther, found, tl))
    return out


def max_reward(reward: str) -> float:
    """R_M of the introspection transform: the terminal reward (episodic), else the largest one-step reward.

    `reward` is a name in `REWARDS`; a task's name gives its paper reward, so callers that pass
    the task keep the paper's R_M.
    """
    spec = REWARDS[reward]
    if spec.task == "episodic":
        return spec.found
    return max(step_reward(spec, o) for o in feasible_outcomes())
