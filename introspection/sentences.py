"""Explanation templates: the paper's sentence, its counterfactual "why not X" form, and short forms.

The paper's template (sec. 5.1): "I moved left because it has a success probability of 97 %,
whereas moving right only has a success probability of 88 %". Comparisons use the rounded
percentages the reader sees, so a sentence never says "97 % > 97 %".

Short forms fit one MAVLink STATUSTEXT (50 characters): "Left 97% > right 88%", with an
optional "#<step> " prefix so that consecutive texts differ (MAVProxy drops a text identical to
the previous one within 2 s).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from protocol.actions import ACTIONS, N_ACTIONS, action_index

STATUSTEXT_LEN = 50
"""Characters in one MAVLink STATUSTEXT."""


def percent(p: float) -> int:
    """A probability as a whole percentage, rounding halves up (0.975 -> 98)."""
    return int(math.floor(float(p) * 100.0 + 0.5))


def _check_probs(probs: ArrayLike) -> tuple[float, ...]:
    # Plain Python: four numbers per decision, and numpy's call overhead would dominate a replay.
    try:
        values = tuple(float(p) for p in probs)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        values = ()
    if len(values) != N_ACTIONS or np.ndim(probs) != 1:
        raise ValueError(f"expected {N_ACTIONS} probabilities (one per action), got shape {np.shape(probs)}")
    if not all(0.0 <= p <= 1.0 for p in values):  # NaN fails the comparison too
        raise ValueError(f"probabilities must lie in [0, 1], got {list(values)!r}")
    return values


def runner_up(probs: ArrayLike, chosen: int | str) -> int:
    """The best action other than the chosen one (lowest index on ties)."""
    return _runner_up(_check_probs(probs), action_index(chosen))


def _other(chosen: int | str, instead: int | str) -> tuple[int, int]:
    """(chosen, asked-about) indices of a counterfactual; ValueError when they are the same move."""
    c, o = action_index(chosen), action_index(instead)
    if c == o:
        raise ValueError(f"the agent did move {ACTIONS[c]}; ask about one of the other moves")
    return c, o


def _runner_up(values: tuple[float, ...], c: int) -> int:
    return max((i for i in range(N_ACTIONS) if i != c), key=lambda i: (values[i], -i))


def _compare(probs: tuple[float, ...], chosen: int, other: int) -> tuple[int, int, str]:
    pc, po = percent(probs[chosen]), percent(probs[other])
    return pc, po, ">" if pc > po else "=" if pc == po else "<"


def _sentence(probs: tuple[float, ...], c: int, o: int) -> str:
    pc, po, rel = _compare(probs, c, o)
    chosen, other = ACTIONS[c], ACTIONS[o]
    if rel == ">":
        return (f"I moved {chosen} because it has a success probability of {pc} %, "
                f"whereas moving {other} only has a success probability of {po} %")
    if rel == "=":
        return (f"I moved {chosen}, which has a success probability of {pc} %; "
                f"moving {other} has the same success probability of {po} %")
    return (f"I moved {chosen} although it has a success probability of only {pc} %, "
            f"whereas moving {other} has a success probability of {po} %")


def explain_choice(probs: ArrayLike, chosen: int | str) -> str:
    """Standalone explanation: the chosen move against the best alternative, in the paper's words."""
    arr = _check_probs(probs)
    c = action_index(chosen)
    return _sentence(arr, c, _runner_up(arr, c))


def explain_why_not(probs: ArrayLike, chosen: int | str, instead: int | str) -> str:
    """Counterfactual answer to "why not <instead>?" for a decision that chose `chosen`."""
    arr = _check_probs(probs)
    c, o = _other(chosen, instead)
    pc, po, rel = _compare(arr, c, o)
    if rel == ">":
        return _sentence(arr, c, o)
    if rel == "=":
        return (f"Moving {ACTIONS[o]} would have been as good: it has a success probability of {po} %, "
                f"the same as moving {ACTIONS[c]}, which I chose")
    return (f"Moving {ACTIONS[o]} would have been better: it has a success probability of {po} %, "
            f"whereas moving {ACTIONS[c]}, which I chose, only has {pc} %")


def explain_all(probs: ArrayLike, chosen: int | str, step: int | None = None) -> str:
    """The long text of the live station: step, the standalone sentence, and the other moves."""
    arr = _check_probs(probs)
    c = action_index(chosen)
    o = _runner_up(arr, c)
    rest = ", ".join(f"{ACTIONS[i]} {percent(arr[i])} %" for i in range(N_ACTIONS) if i not in (c, o))
    prefix = "" if step is None else f"Step {int(step)}: "
    return f"{prefix}{_sentence(arr, c, o)} ({rest})."


def _fit(text: str) -> str:
    if len(text) > STATUSTEXT_LEN:  # cannot happen with 4 action names and a 64-bit step; guard anyway
        raise ValueError(f"short form longer than {STATUSTEXT_LEN} characters: {text!r}")
    return text


def short_choice(probs: ArrayLike, chosen: int | str, step: int | None = None) -> str:
    """Short form within 50 characters: "#12 Left 97% > forward 90%" (the runner-up)."""
    arr = _check_probs(probs)
    c = action_index(chosen)
    o = _runner_up(arr, c)
    pc, po, rel = _compare(arr, c, o)
    prefix = "" if step is None else f"#{int(step)} "
    return _fit(f"{prefix}{ACTIONS[c].capitalize()} {pc}% {rel} {ACTIONS[o]} {po}%")


def short_why_not(probs: ArrayLike, chosen: int | str, instead: int | str, step: int | None = None) -> str:
    """Short counterfactual within 50 characters: "#12 Why not right? 88% < left 97%"."""
    arr = _check_probs(probs)
    c, o = _other(chosen, instead)
    pc, po, rel = _compare(arr, c, o)
    flipped = {">": "<", "=": "=", "<": ">"}[rel]
    prefix = "" if step is None else f"#{int(step)} "
    return _fit(f"{prefix}Why not {ACTIONS[o]}? {po}% {flipped} {ACTIONS[c]} {pc}%")


# -- Honest sentences for any estimator ------------------------------------------------------------
# The paper's template above orders two numbers. With an estimate that has an uncertainty (and an
# agent whose greedy choice is not always its best move), a sentence must not claim more than the
# estimate says: within the uncertainty the moves are "about as good"; where the chosen move has
# the lower estimate, the sentence says so.

def _steps(steps: float) -> str:
    return "" if not math.isfinite(steps) else f", about {int(round(steps))} steps"


def relation(est, c: int, o: int) -> str:
    """">" when the chosen move is honestly better than `o`, "~" about as good, "<" worse (by this estimate)."""
    if est.about_equal(c, o):
        return "~"
    return ">" if est.success[c] > est.success[o] else "<"


def honest_choice(est, chosen: int | str) -> str:
    """The chosen move against the best alternative, claiming no order the estimate does not support."""
    c = action_index(chosen)
    o = _runner_up(tuple(est.success), c)
    pc, po = percent(est.success[c]), percent(est.success[o])
    me, other = ACTIONS[c], ACTIONS[o]
    rel = relation(est, c, o)
    if rel == ">":
        return (f"I moved {me} because it has a success probability of {pc} %{_steps(est.steps[c])}, "
                f"whereas moving {other} only has a success probability of {po} %")
    if rel == "~":
        return f"I moved {me} ({pc} %{_steps(est.steps[c])}); moving {other} is about as good ({po} %)"
    return f"I moved {me} ({pc} %{_steps(est.steps[c])}), although moving {other} had a higher estimated success ({po} %)"


def honest_all(est, chosen: int | str, step: int | None = None, beside: tuple[str, tuple[float, ...]] | None = None) -> str:
    """The long text: step, the honest sentence, the other moves with their steps, the paper's figure beside."""
    c = action_index(chosen)
    o = _runner_up(tuple(est.success), c)
    rest = ", ".join(f"{ACTIONS[i]} {percent(est.success[i])} %{_steps(est.steps[i])}"
                     for i in range(N_ACTIONS) if i not in (c, o))
    prefix = "" if step is None else f"Step {int(step)}: "
    text = f"{prefix}{honest_choice(est, c)} ({rest})."
    if beside is not None:
        name, probs = beside
        text += f" The {name} method says {ACTIONS[c]} {percent(probs[c])} %, {ACTIONS[o]} {percent(probs[o])} %."
    return text


def honest_why_not(est, chosen: int | str, instead: int | str) -> str:
    """Counterfactual "why not <instead>?" from an estimate, as honest as `honest_choice`."""
    c, o = _other(chosen, instead)
    pc, po = percent(est.success[c]), percent(est.success[o])
    rel = relation(est, c, o)
    if rel == ">":
        return (f"Moving {ACTIONS[o]} has a success probability of {po} %{_steps(est.steps[o])}, "
                f"whereas moving {ACTIONS[c]}, which I chose, has {pc} %")
    if rel == "~":
        return f"Moving {ACTIONS[o]} would have been about as good: {po} % against {pc} % for {ACTIONS[c]}, which I chose"
    return (f"Moving {ACTIONS[o]} had a higher estimated success: {po} %{_steps(est.steps[o])}, "
            f"whereas moving {ACTIONS[c]}, which I chose, has {pc} %")


def honest_short(est, chosen: int | str, step: int | None = None) -> str:
    """Short form within 50 characters: "#12 Left 97% > right 88% 11st", "~" about equal, "<" worse."""
    c = action_index(chosen)
    o = _runner_up(tuple(est.success), c)
    prefix = "" if step is None else f"#{int(step)} "
    text = f"{prefix}{ACTIONS[c].capitalize()} {percent(est.success[c])}% {relation(est, c, o)} {ACTIONS[o]} {percent(est.success[o])}%"
    steps = est.steps[c]
    with_steps = f"{text} {int(round(steps))}st" if math.isfinite(steps) else text
    return _fit(with_steps if len(with_steps) <= STATUSTEXT_LEN else text)


def honest_short_why_not(est, chosen: int | str, instead: int | str, step: int | None = None) -> str:
    """Short counterfactual within 50 characters: "#12 Why not right? 88% < left 97%"."""
    c, o = _other(chosen, instead)
    flipped = {">": "<", "~": "~", "<": ">"}[relation(est, c, o)]
    prefix = "" if step is None else f"#{int(step)} "
    return _fit(f"{prefix}Why not {ACTIONS[o]}? {percent(est.success[o])}% {flipped} {ACTIONS[c]} {percent(est.success[c])}%")
