"""The `rollout` success estimate: the agent's own greedy policy, simulated from where the drone is.

The question an operator asks is "if the drone moves left now and then keeps following its
policy, how likely is it to find the mailbox in time?". The agent does not know where the
mailbox is, so neither does this estimate: it weighs every cell centre by how well it explains
the range readings taken since the episode began (or the last find), Gaussian errors of
`range_sigma` metres, uniform prior, then simulates each action followed by the greedy policy
in the grid world for each plausible mailbox (all of them, or a weighted draw of
`max_candidates`) and averages. Move failures (`sigma`) and range noise enter the simulation as
they enter `learner.estimates.rollouts`. With one exact reading the mailbox could be on a whole ring of
cells and the estimate is honest about it; after a few readings from different cells it is
usually pinned down.

Beside the mean steps to the find it gives their 80 % interval (`steps_low`, `steps_high`): the
weighted 10th and 90th percentiles of the simulated steps (each whole count spread over its unit bin,
`unit_quantiles`) over the rollouts that found the mailbox,
each rollout weighted by its candidate's posterior weight over the repeats, so the interval holds
the spread across plausible mailboxes and across random outcomes.

It is computed where the model is (the pilot, the fidelity audit) and travels in the decision
message, so a station or a replay shows it without the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flightsim.world import WorldConfig
from learner.estimates.rollouts import (Drones, cell_centres, effective_size, mailbox_posterior, posterior_sample,
                                        rollout, standard_error)
from learner.task.observation import N_ACTIONS
from protocol.mailbox_posterior import ResidualSums

STEPS_INTERVAL = (0.1, 0.9)
"""The quantiles of the steps to the find that `steps_low` and `steps_high` are: an 80 % interval."""


@dataclass(frozen=True)
class RolloutSettings:
    """How hard the estimate looks: candidates per decision and rollouts per candidate and action."""

    max_candidates: int = 32
    repeats: int = 1
    """Rollouts per (candidate, action); raised automatically to `random_repeats` when outcomes are random."""
    random_repeats: int = 4


@dataclass(frozen=True)
class RolloutEstimate:
    """Per state and action: success, expected steps to the find (NaN where none), standard error, the steps' interval."""

    success: np.ndarray
    steps: np.ndarray
    spread: np.ndarray
    candidates: np.ndarray
    """Mailbox positions simulated per state."""
    steps_low: np.ndarray
    """The 10th percentile of the steps to the find over the weighted rollouts that found it, each whole count spread
    over its unit bin (`unit_quantiles`; NaN where none found it)."""
    steps_high: np.ndarray
    """The 90th percentile, likewise: with `steps_low` the 80 % interval of the steps to the find."""
    steps_order: np.ndarray | None = None
    """(N, 4, 4): the weighted share of paired rollouts (same candidate, same repeat) in which action a finds the
    mailbox sooner than action b (ties and both failing count half; a find beats none)."""


def unit_quantiles(values: np.ndarray, weights: np.ndarray, qs: tuple[float, ...]) -> np.ndarray:
    """Quantiles of weighted whole step counts, each count spread evenly over its unit bin [k - 0.5, k + 0.5].

    The steps to a find are whole moves, and outcomes bunch on a few counts; an interval between the
    counts' own quantiles would hold far more than its share (a mailbox pinned down: 12 steps, 12 to 12,
    holding 100 %). Spread over their bins, the 10th-90th percentile interval holds 80 % of the outcomes'
    weight (`introspection.metrics.interval_share` scores a flown count the same way)."""
    counts, at = np.unique(np.asarray(values, dtype=float), return_inverse=True)
    mass = np.bincount(at.ravel(), weights=np.asarray(weights, dtype=float).ravel(), minlength=len(counts))
    mass = mass / mass.sum()
    cum = np.cumsum(mass)
    # the first count whose cumulative weight reaches q, and how far into its bin q falls
    k = np.minimum(np.searchsorted(cum, np.asarray(qs) - 1e-12, side="left"), len(counts) - 1)
    into = (np.asarray(qs) - (cum[k] - mass[k])) / np.where(mass[k] > 0, mass[k], 1.0)
    return counts[k] - 0.5 + np.clip(into, 0.0, 1.0)


def _steps_interval(row_state: np.ndarray, w: np.ndarray, succ: np.ndarray, st: np.ndarray,
                    n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per state and action, the STEPS_INTERVAL quantiles of the found rollouts' steps (rows: candidates)."""
    low = np.full((n, N_ACTIONS), np.nan)
    high = np.full((n, N_ACTIONS), np.nan)
    repeats = succ.shape[2]
    for i in range(n):
        rows = np.flatnonzero(row_state == i)
        # Each repeat of a candidate carries an equal share of the candidate's weight.
        rw = np.repeat(w[rows], repeats)
        for a in range(N_ACTIONS):
            found = succ[rows, a].ravel()
            if found.any() and rw[found].sum() > 0:
                low[i, a], high[i, a] = unit_quantiles(st[rows, a].ravel()[found], rw[found], STEPS_INTERVAL)
    return low, high


def _steps_order(row_state: np.ndarray, w: np.ndarray, succ: np.ndarray, st: np.ndarray, n: int) -> np.ndarray:
    """Per state, P(action a's rollout finds sooner than action b's) over paired rollouts, weighted."""
    t = np.where(succ, st, np.inf)  # (rows, actions, repeats)
    a, b = t[:, :, None, :], t[:, None, :, :]
    wins = (a < b) + 0.5 * (a == b)  # inf == inf: both failed, a tie
    per_row = wins.mean(axis=3)
    out = np.zeros((n, N_ACTIONS, N_ACTIONS))
    np.add.at(out, row_state, w[:, None, None] * per_row)
    total = np.bincount(row_state, weights=w, minlength=n)
    return out / np.where(total > 0, total, 1.0)[:, None, None]


def estimate(layers: list, mode: str, config: WorldConfig, drones: Drones, histories: list[np.ndarray],
             steps_left: np.ndarray, rng: np.random.Generator, sigma: float = 0.0, range_noise: float = 0.0,
             range_sigma: float | None = None, settings: RolloutSettings = RolloutSettings(),
             sums: Sequence[ResidualSums] | None = None) -> RolloutEstimate:
    """The rollout estimate for a batch of decision states (one simulation batch for all of them). `sums`: per state,
    residual sums kept between calls for its mailbox posterior (`ResidualSums`, updated here with its history)."""
    n = len(drones.cell)
    random = sigma > 0 or range_noise > 0
    repeats = settings.random_repeats if random else settings.repeats
    r_sigma = range_noise if range_sigma is None else range_sigma
    cand = cell_centres(config)
    rows, weights, owner, exact = [], [], [], np.ones(n, dtype=bool)
    for i in range(n):
        post = (mailbox_posterior(histories[i], config, r_sigma) if sums is None
                else sums[i].update(histories[i]).posterior(r_sigma))
        idx, w = posterior_sample(post, settings.max_candidates, rng)
        exact[i] = len(np.unique(idx)) == len(idx) and np.isclose(post[idx].sum(), 1.0)
        rows.append(np.full(len(idx), i))
        weights.append(w)
        owner.append(idx)
    row_state = np.concatenate(rows)
    w = np.concatenate(weights)
    # The rollouts share the decision states' beliefs (`rollout`'s `belief`) rather than copy one per rollout.
    belief = None if mode != "belief" else drones.ensure_belief(config)
    sim = drones.take(row_state, belief=False)
    sim.mailbox = cand[np.concatenate(owner)]
    # `rollouts.action_outcomes` step for step (the same batch, the same draws), keeping every rollout's steps
    # for the interval where it keeps only their mean.
    m = len(row_state)
    idx = np.repeat(np.arange(m), N_ACTIONS * repeats)
    first = np.tile(np.repeat(np.arange(N_ACTIONS), repeats), m)
    left = np.asarray(steps_left)[row_state][idx]
    out = rollout(layers, mode, config, sim.take(idx, belief=False), first, left, sigma, range_noise, rng,
                  belief=None if belief is None else (belief, row_state[idx]))
    succ = out.success.reshape(m, N_ACTIONS, repeats)
    all_st = out.steps.reshape(m, N_ACTIONS, repeats).astype(float)
    p = succ.mean(axis=2)
    with np.errstate(invalid="ignore"):
        st = np.where(succ.any(axis=2), (all_st * succ).sum(axis=2) / np.maximum(succ.sum(axis=2), 1), np.nan)
    success = np.zeros((n, p.shape[1]))
    np.add.at(success, row_state, w[:, None] * p)
    found_w = w[:, None] * p
    steps_sum = np.zeros_like(success)
    np.add.at(steps_sum, row_state, np.where(p > 0, found_w * np.nan_to_num(st), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        steps = np.where(success > 0, steps_sum / success, np.nan)
    spread = np.zeros_like(success)
    counts = np.bincount(row_state, minlength=n)
    for i in range(n):
        if exact[i] and not random:
            continue  # every plausible mailbox simulated once, outcomes deterministic: no sampling error
        n_eff = effective_size(w[row_state == i]) * repeats
        spread[i] = standard_error(success[i], n_eff)
    low, high = _steps_interval(row_state, w, succ, all_st, n)
    order = _steps_order(row_state, w, succ, all_st, n)
    return RolloutEstimate(np.clip(success, 0.0, 1.0), steps, spread, counts, low, high, order)
