"""Claims checked against what happened: claim precision, overall and per measure.

A claim (`introspection.contrast.Claim`, or its record form) says one move beats another on success
or on expected steps. The truth per decision and move is a success rate `y` (0/1 for one outcome,
a rate over `repeats` outcomes) and the mean steps to the find `steps` of the successes, with its
standard error `steps_se` where outcomes are random. A claim is *confirmed* when the truth orders the
two moves its way, *contradicted* when the truth orders them the other way, and a *tie* when the truth
cannot tell them apart: both found in the same steps, both successes of a success claim, or, where the
truth is itself a Monte-Carlo mean, a difference within twice its standard error (the truth's own dice
would order them either way). Claim precision is confirmed / (confirmed + contradicted): ties say
nothing either way, and their count is reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from protocol.actions import ACTIONS

OUTCOMES = ("confirmed", "contradicted", "tie")


def _get(claim: Any, key: str) -> Any:
    return claim[key] if isinstance(claim, Mapping) else getattr(claim, key)


RESOLVE_Z = 2.0
"""A truth difference within this many of its standard errors is a tie: the truth cannot order the two moves."""


def verdict(claim: Any, y: Sequence[float], steps: Sequence[float], steps_se: Sequence[float] | None = None,
            repeats: int = 1) -> str:
    """"confirmed", "contradicted" or "tie" for one claim against one decision's truth per move."""
    b, w = ACTIONS.index(_get(claim, "better")), ACTIONS.index(_get(claim, "worse"))
    if _get(claim, "measure") == "success":
        yb, yw = float(y[b]), float(y[w])
        diff = yb - yw
        if repeats > 1 and abs(diff) <= RESOLVE_Z * math.sqrt((yb * (1 - yb) + yw * (1 - yw)) / repeats):
            diff = 0.0
    else:
        # a move that never found the mailbox took forever; a move found more often is quicker where steps tie
        sb = float(steps[b]) if float(y[b]) > 0 and math.isfinite(steps[b]) else math.inf
        sw = float(steps[w]) if float(y[w]) > 0 and math.isfinite(steps[w]) else math.inf
        diff = 0.0 if sb == sw else (1.0 if sb < sw else -1.0)
        if steps_se is not None and math.isfinite(sb) and math.isfinite(sw):
            err = math.hypot(float(steps_se[b]), float(steps_se[w]))
            if math.isfinite(err) and abs(sw - sb) <= RESOLVE_Z * err:
                diff = 0.0
    return "confirmed" if diff > 0 else "contradicted" if diff < 0 else "tie"


def claim_scores(claims: Iterable[Iterable[Any]], y: np.ndarray, steps: np.ndarray, steps_se: np.ndarray | None = None,
                 repeats: int = 1) -> dict[str, Any]:
    """Per decision its claims; `y`/`steps`/`steps_se` (decisions, moves) the truth over `repeats` outcomes per move.
    Precision overall and per measure."""
    counts: dict[str, dict[str, int]] = {}
    decisions = with_claims = 0
    for i, row in enumerate(claims):
        decisions += 1
        row = list(row)
        with_claims += bool(row)
        for c in row:
            for key in ("all", _get(c, "measure")):
                counts.setdefault(key, dict.fromkeys(OUTCOMES, 0))[
                    verdict(c, y[i], steps[i], None if steps_se is None else steps_se[i], repeats)] += 1

    def precision(k: dict[str, int]) -> float | None:
        n = k["confirmed"] + k["contradicted"]
        return k["confirmed"] / n if n else None

    out: dict[str, Any] = {"decisions": decisions, "with_claims": with_claims,
                           "share_with_claims": with_claims / decisions if decisions else None}
    for key in ("all", "success", "steps"):
        k = counts.get(key, dict.fromkeys(OUTCOMES, 0))
        out[key] = {"claims": sum(k.values()), **k, "precision": precision(k)}
    return out
