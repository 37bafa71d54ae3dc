"""What the station said in flight against what each flight then did.

Per decision of a flown mission (the live explanation, regenerated from the flight's tlog), the chosen
move's estimate is scored against the flight itself: the success estimate against whether the next
find came within the decision's horizon (`Decision.steps_left`), the expected steps against the steps
the flight then took, the 80 % interval against those steps. A decision whose horizon the flight did
not live to see (the mission ended first, without a find) is censored, not a failure.

The flight shows only the chosen move's outcome, so the texts' claims (which compare moves) are
scored against the grid world's Monte-Carlo truth *at the flown state*: the true mailbox, the drone's
own readings since the last find, and the sensor noise of the flight. That is as close to the flight
as a counterfactual can get; it leaves out wind, which changes time, not the steps a move takes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flightsim.grid import EPISODE_LIMIT
from flightsim.world import WorldConfig
from introspection import metrics
from introspection.claim_check import claim_scores
from introspection.contrast import STEPS
from introspection.explainer import Explanation
from learner.estimates.rollout_estimate import RolloutSettings, estimate
from learner.estimates.rollouts import FIELDS, Drones, action_outcome_stats
from learner.task.belief import from_readings, gaussian_from_readings
from protocol.mailbox_posterior import RANGE_SIGMA_M, ReadingRun

QUICKER_FLAG = 2.0
"""Steps: a decision whose own estimate says another move is at least this much quicker must be flagged."""
TRUTH_REPEATS = 64
"""Grid rollouts per (decision, move) for the claims' truth when outcomes are random: the standard error of a
difference between two moves is then a sixth of the steps' spread (sqrt(2 / 64)); a smaller difference is a tie."""


@dataclass
class Flight:
    """One flown mission: its explanations in order, its flight log, the mailboxes in the order they spawned."""

    explanations: list[Explanation]
    log: dict[str, Any]
    mailboxes: list[tuple[float, float]]
    range_noise: float = 0.0
    sigma: float = 0.0
    name: str = ""


@dataclass
class Scored:
    """Per decision: estimate, outcome, truth per move at the flown state, and the text's claims."""

    p: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    """1 found within the horizon, 0 not; censored decisions are left out of p and y."""
    steps_pred: list[float] = field(default_factory=list)
    steps_flown: list[float] = field(default_factory=list)
    steps_low: list[float] = field(default_factory=list)
    steps_high: list[float] = field(default_factory=list)
    claims: list[tuple] = field(default_factory=list)
    truth_y: list[np.ndarray] = field(default_factory=list)
    truth_steps: list[np.ndarray] = field(default_factory=list)
    truth_se: list[np.ndarray] = field(default_factory=list)
    """The standard error of each truth's mean steps (0 where outcomes are not random)."""
    truth_repeats: int = 1
    decisions: int = 0
    censored: int = 0
    flagged: int = 0
    quicker_seen: int = 0
    """Decisions whose own estimate says another move is >= QUICKER_FLAG steps quicker."""
    quicker_flagged: int = 0


def horizon(e: Explanation) -> int:
    """The steps the decision's success is judged within: what it carried, else the episode's limit."""
    d = e.decision
    if d.steps_left > 0:
        return int(d.steps_left)
    return EPISODE_LIMIT - d.step if d.task_name == "episodic" else EPISODE_LIMIT


def outcome(e: Explanation, found_steps: list[int], flown: int) -> tuple[float | None, float]:
    """(1/0 found within the horizon or None if censored, steps to the next find or NaN).

    A failure only where the flight lived through the whole horizon without a find; a mission that stopped at
    its own step count first (a non-episodic run of 200 steps, a decision at step 120 with 150 to go) says
    nothing about that decision. A step budget is part of the horizon, so a search it ended is judged."""
    s = e.decision.step
    nxt = next((f for f in found_steps if f > s), None)
    h = horizon(e)
    if nxt is not None:
        return float(nxt - s <= h), float(nxt - s)
    if flown - s >= h:
        return 0.0, math.nan
    return None, math.nan


def _readings(expl: list[Explanation]) -> list[np.ndarray]:
    """Per decision, the (north, east, range) readings since the start or the last find, its own last."""
    run = ReadingRun()
    return [np.array(run.add(e.decision)) for e in expl]


MAX_SKIPPED = 4
"""Mailboxes of the list the vehicle may have found on the way to the start cell, before the search began."""


def mailboxes_at(expl: list[Explanation], mailboxes: list[tuple[float, float]]) -> np.ndarray:
    """Per decision the mailbox the vehicle then had: the list's order from the offset its range readings fit best.

    The vehicle counts a find wherever the drone passes within the found radius of a mailbox, on the
    way to the start cell too, so a search of respawning mailboxes may begin at a later one of the list."""
    boxes = np.asarray(mailboxes, dtype=float)
    found = np.array([e.decision.found for e in expl])
    pos = np.array([(e.decision.north, e.decision.east) for e in expl], dtype=float)
    seen = np.array([e.decision.range_m for e in expl], dtype=float)

    def misfit(k: int) -> float:
        r = np.hypot(*(pos - boxes[(found + k) % len(boxes)]).T)
        return float(np.sum((r - seen) ** 2))

    k = min(range(min(len(boxes), MAX_SKIPPED + 1)), key=misfit)
    return boxes[(found + k) % len(boxes)]


def score_flight(f: Flight, layers: list, mode: str, config: WorldConfig, into: Scored, rng: np.random.Generator,
                 rollout: RolloutSettings = RolloutSettings()) -> None:
    """Add one flight's decisions to `into`."""
    if not f.explanations:
        return
    log = f.log
    # counted over the whole flight, as decisions are (the log's found_steps restart with each episode)
    flown_steps = log.get("steps", [])
    found_steps = [i + 1 for i, rec in enumerate(flown_steps) if rec.get("found")]
    flown = len(flown_steps)
    readings = _readings(f.explanations)
    n = len(f.explanations)
    drones = _drones(f.explanations, readings, mode, config)
    drones.mailbox = mailboxes_at(f.explanations, f.mailboxes)
    left = np.array([horizon(e) for e in f.explanations])
    # the pilot's own interval where its companion message carried one; else what the pilot computes without
    # a learnt world (the flight's move-failure share, exact simulated readings, RANGE_SIGMA_M for the posterior)
    pilot_sigma = float(f.explanations[-1].decision.sigma)
    carried = all(e.extension is not None for e in f.explanations)
    ro = None if carried else estimate(layers, mode, config, drones, readings, left, rng, pilot_sigma, 0.0,
                                       RANGE_SIGMA_M, rollout)
    repeats = TRUTH_REPEATS if (f.sigma > 0 or f.range_noise > 0) else 1
    ty, ts, tse = action_outcome_stats(layers, mode, config, drones, left, repeats, f.sigma, f.range_noise, rng)
    into.truth_repeats = max(into.truth_repeats, repeats)
    for i, e in enumerate(f.explanations):
        into.decisions += 1
        c = e.decision.action
        into.flagged += int(e.flagged)
        if e.contrast is not None:
            quicker = any(x.measure == STEPS and x.relation == "<" and x.difference >= QUICKER_FLAG
                          for x in e.contrast.comparisons)
            into.quicker_seen += int(quicker)
            into.quicker_flagged += int(quicker and e.flagged)
        into.claims.append(e.claims)
        into.truth_y.append(ty[i])
        into.truth_steps.append(ts[i])
        into.truth_se.append(tse[i])
        y, steps = outcome(e, found_steps, flown)
        if y is None:
            into.censored += 1
            continue
        into.p.append(float(e.probabilities[c]))
        into.y.append(y)
        if math.isfinite(steps) and math.isfinite(e.steps[c]):
            into.steps_pred.append(float(e.steps[c]))
            into.steps_flown.append(steps)
            ext = e.extension
            into.steps_low.append(float(ext.steps_low[c] if ext is not None else ro.steps_low[i, c]))
            into.steps_high.append(float(ext.steps_high[c] if ext is not None else ro.steps_high[i, c]))


def belief_noise(e: Explanation) -> float | None:
    """The range noise the agent's likelihood belief weighed its readings with at this decision (None: the count
    filter), as its companion carried it."""
    ext = e.extension
    return None if ext is None or math.isnan(ext.belief_noise) else float(ext.belief_noise)


def _drones(expl: list[Explanation], readings: list[np.ndarray], mode: str, config: WorldConfig) -> Drones:
    """The flown decision states as the rollouts' drones (the agent's belief rebuilt from the readings)."""
    noises = [belief_noise(e) if mode == "belief" else None for e in expl]
    if len({n is None for n in noises}) > 1:
        raise ValueError("a flight whose decisions mix the count filter and the likelihood belief")
    parts = [Drones.at(e.decision.state, e.decision.range_m,
                       None if mode != "belief" else from_readings(r, config) if n is None
                       else gaussian_from_readings(r, config), n) for e, r, n in zip(expl, readings, noises)]
    stacked = [None if getattr(parts[0], name) is None else np.concatenate([getattr(d, name) for d in parts])
               for name in FIELDS]
    return Drones(*stacked)


def summarise(s: Scored) -> dict[str, Any]:
    """The flight-fidelity figures: success calibration, expected steps, interval coverage, claims and flags."""
    p, y = np.array(s.p), np.array(s.y)
    out: dict[str, Any] = {"decisions": s.decisions, "censored": s.censored, "scored": len(p)}
    if len(p):
        out["success"] = {"base_rate": float(y.mean()), "mean_estimate": float(p.mean()),
                          "brier": metrics.brier(p, y), "base_rate_brier": metrics.base_rate_brier(y),
                          "brier_skill": metrics.brier_skill(p, y), "ece": metrics.ece(p, y)}
    pred, flown = np.array(s.steps_pred), np.array(s.steps_flown)
    if len(pred):
        lo, hi = np.array(s.steps_low), np.array(s.steps_high)
        ok = np.isfinite(lo) & np.isfinite(hi)
        inside = metrics.interval_share(lo[ok], hi[ok], flown[ok])
        mae = float(np.mean(np.abs(pred - flown)))
        out["steps"] = {"decisions": len(pred), "mean_predicted": float(pred.mean()), "mean_flown": float(flown.mean()),
                        "bias": float(np.mean(pred - flown)), "mae": mae, "mae_over_mean": mae / float(flown.mean()),
                        "interval": "10th-90th percentile of the rollouts' steps, each whole count over its unit bin "
                                    "(80 %); a flown count scores the share of its bin inside",
                        "interval_coverage": float(inside.mean()) if ok.any() else None}
    if s.claims:
        out["claims"] = claim_scores(s.claims, np.array(s.truth_y), np.array(s.truth_steps), np.array(s.truth_se),
                                     s.truth_repeats)
        out["claims"]["truth_repeats"] = s.truth_repeats
    out["flags"] = {"flagged": s.flagged, "share_flagged": s.flagged / s.decisions if s.decisions else None,
                    "another_move_2_steps_quicker": s.quicker_seen, "of_those_flagged": s.quicker_flagged}
    return out
