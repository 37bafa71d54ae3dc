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

from introspection.contrast import STEPS, SUCCESS, Contrast, compare, contrast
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


# -- Contrastive sentences for any estimator -------------------------------------------------------
# The paper's template above orders two numbers. With an estimate that has an uncertainty (and an
# agent whose greedy choice is not always its best move), a sentence must not claim more than the
# estimate says. `introspection.contrast` decides what differs (success first, then expected steps);
# the text below says it, and every order it states is one of the contrast's claims.

def plural(n: int, word: str) -> str:
    """ "1 step", "2 steps"."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _steps(steps: float) -> str:
    return "" if not math.isfinite(steps) else f", about {plural(int(round(steps)), 'step')}"


def _to_find(steps: float, seconds_per_move: float | None, interval: tuple[float, float] | None = None) -> str:
    """ "about 16 steps (32 s; 80 %: 12-21) to the mailbox"; "" when the estimate has no steps."""
    if not math.isfinite(steps):
        return ""
    n = int(round(steps))
    notes = []
    if seconds_per_move and math.isfinite(seconds_per_move):
        notes.append(f"{int(round(steps * seconds_per_move))} s")
    # the interval's ends lie inside the bins of whole counts (rollout_estimate.unit_quantiles): name the counts
    if interval is not None and all(math.isfinite(v) for v in interval) and round(interval[1]) > round(interval[0]):
        notes.append(f"80 %: {int(round(interval[0]))}-{int(round(interval[1]))}")
    return f"about {plural(n, 'step')}{' (' + '; '.join(notes) + ')' if notes else ''} to the mailbox"


def _names(idx: list[int]) -> str:
    names = [ACTIONS[i] for i in idx]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def _clauses(est, comparisons) -> tuple[list[str], list[tuple[str, bool, int]], list[str]]:
    """(statements about the other moves, (moves, several, percent) of the less likely ones, "although" clauses)."""
    groups: dict[tuple[str, str, int], list[int]] = {}
    for cmp in comparisons:
        size = max(int(round(cmp.difference)), 1) if cmp.measure == STEPS else percent(est.success[cmp.other])
        key = (cmp.relation, cmp.measure, size if cmp.relation != "~" else 0)
        groups.setdefault(key, []).append(cmp.other)
    same, slower, lower, although = [], [], [], []
    for (rel, measure, size), idx in groups.items():
        who, many = _names(idx), len(idx) > 1
        if rel == "~":
            same.append(f"{who.replace(' or ', ' and ')} {'are' if many else 'is'} "
                        f"{'as quick' if measure == STEPS else 'about as good'}")
        elif rel == ">" and measure == STEPS:
            slower.append((who, plural(size, "step")))
        elif rel == ">":
            lower.append((who.replace(" or ", " and "), many, size))
        elif measure == STEPS:
            although.append(f"moving {who} would have been about {plural(size, 'step')} quicker")
        else:
            although.append(f"moving {who} has a higher success probability ({size} %)")
    said = list(same)
    if slower:
        (who, d), more = slower[0], "".join(f", {w} about {n}" for w, n in slower[1:])
        said.append(f"{who} would take about {d} more{more}")
    return said, lower, although


def _listing(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def honest_choice(est, chosen: int | str, seconds_per_move: float | None = None,
                  interval: tuple[float, float] | None = None) -> str:
    """The chosen move against the best alternative and the others, claiming no order the estimate does not support."""
    c = action_index(chosen)
    k = contrast(est, c)
    pc, me = percent(est.success[c]), ACTIONS[c]
    to_find = _to_find(est.steps[c], seconds_per_move, interval)
    best = k.best
    if best.measure == SUCCESS and best.relation == ">":
        # the paper's sentence, with the foil's outcome beside the fact's
        said, lower, although = _clauses(est, k.comparisons[1:])
        head = (f"I moved {me} because it has a success probability of {pc} %{', ' + to_find if to_find else ''}, "
                f"whereas moving {_listing([f'{ACTIONS[best.other]} only has {percent(est.success[best.other])} %', *(f'{w} {p} %' for w, _m, p in lower)])}")
    else:
        said, lower, although = _clauses(est, k.comparisons)
        head = f"I moved {me}: {pc} % success" + (f", {to_find}" if to_find else "")
        if lower:
            (who, many, p), rest = lower[0], "".join(f", {w} {q} %" for w, _m, q in lower[1:])
            said.append(f"{who} only {'have' if many else 'has'} {p} %{rest}")
    text = "; ".join([head, *said])
    return text + (", although " + " and ".join(although) if although else "")


def honest_all(est, chosen: int | str, step: int | None = None, seconds_per_move: float | None = None,
               interval: tuple[float, float] | None = None) -> str:
    """The long text: step and the contrastive sentence over every move."""
    prefix = "" if step is None else f"Step {int(step)}: "
    return f"{prefix}{honest_choice(est, chosen, seconds_per_move, interval)}."


def honest_why_not(est, chosen: int | str, instead: int | str) -> str:
    """Counterfactual "why not <instead>?" from an estimate, as honest as `honest_choice`."""
    c, o = _other(chosen, instead)
    pc, po = percent(est.success[c]), percent(est.success[o])
    k = compare(est, c, o)
    me, other = ACTIONS[c], ACTIONS[o]
    if k.measure == STEPS and k.relation != "~":
        d = plural(max(int(round(k.difference)), 1), "step")
        if k.relation == ">":
            return (f"Moving {other} would have taken about {d} more: {po} %{_steps(est.steps[o])}, "
                    f"whereas moving {me}, which I chose, has {pc} %{_steps(est.steps[c])}")
        return (f"Moving {other} would have been about {d} quicker: {po} %{_steps(est.steps[o])}, "
                f"whereas moving {me}, which I chose, has {pc} %{_steps(est.steps[c])}")
    if k.relation == ">":
        return (f"Moving {other} has a success probability of {po} %{_steps(est.steps[o])}, "
                f"whereas moving {me}, which I chose, has {pc} %")
    if k.relation == "~":
        return f"Moving {other} would have been about as good: {po} % against {pc} % for {me}, which I chose"
    return (f"Moving {other} had a higher estimated success: {po} %{_steps(est.steps[o])}, "
            f"whereas moving {me}, which I chose, has {pc} %")


_SHORT_NAMES = {"left": "lt", "right": "rt", "forward": "fwd", "backward": "back"}


def _short_parts(est, k: Contrast, names: dict[str, str]) -> list[str]:
    parts = []
    for cmp in k.comparisons:
        name, d = names[ACTIONS[cmp.other]], cmp.difference
        if cmp.relation == "~":
            parts.append(f"{name} same")
        elif cmp.measure == STEPS:
            parts.append(f"{name} {'+' if cmp.relation == '>' else '-'}{max(int(round(d)), 1)}{'' if cmp.relation == '>' else '!'}")
        else:
            parts.append(f"{name} {percent(est.success[cmp.other])}%{'' if cmp.relation == '>' else '!'}")
    return parts


def honest_short(est, chosen: int | str, step: int | None = None) -> str:
    """Short form within 50 characters, the same comparisons as the long text:
    "#12 Forward 100% 16st: right same, left +2" ("+2": 2 steps slower, "-2!": 2 quicker, flagged)."""
    c = action_index(chosen)
    k = contrast(est, c)
    prefix = "" if step is None else f"#{int(step)} "
    steps = est.steps[c]
    st = f" {int(round(steps))}st" if math.isfinite(steps) else ""
    head = f"{prefix}{ACTIONS[c].capitalize()} {percent(est.success[c])}%"
    full = {a: a for a in ACTIONS}
    for names, with_steps in ((full, True), (_SHORT_NAMES, True), (_SHORT_NAMES, False)):
        text = f"{head}{st if with_steps else ''}: " + ", ".join(_short_parts(est, k, names))
        if len(text) <= STATUSTEXT_LEN:
            return text
    best = k.best  # the best alternative alone
    return _fit(f"{head}{st}: " + _short_parts(est, Contrast(c, (best,)), _SHORT_NAMES)[0])


def honest_short_why_not(est, chosen: int | str, instead: int | str, step: int | None = None) -> str:
    """Short counterfactual within 50 characters: "#12 Why not right? 88% < left 97%"."""
    c, o = _other(chosen, instead)
    k = compare(est, c, o)
    flipped = {">": "<", "~": "~", "<": ">"}[k.relation]
    prefix = "" if step is None else f"#{int(step)} "
    if k.measure == STEPS and k.relation != "~":
        # fewer steps is better: the quicker move gets the ">"
        d = max(int(round(k.difference)), 1)
        word, sign = ("slower", "+") if k.relation == ">" else ("quicker", "-")
        text = f"{prefix}Why not {ACTIONS[o]}? {plural(d, 'step')} {word} than {ACTIONS[c]}"
        return text if len(text) <= STATUSTEXT_LEN else _fit(f"{prefix}Why not {ACTIONS[o]}? {sign}{d}st vs {ACTIONS[c]}")
    return _fit(f"{prefix}Why not {ACTIONS[o]}? {percent(est.success[o])}% {flipped} {ACTIONS[c]} {percent(est.success[c])}%")
