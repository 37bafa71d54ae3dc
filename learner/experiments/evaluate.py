"""Evaluation of a trained agent: success rate and path length against the optimal Manhattan path."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from flightsim.grid import EPISODE_LIMIT, Noise, cell_index
from learner.task.grid_env import make_grid_env
from learner.policy import q_values
from learner.estimates.rollouts import Drones, move, observe

EVAL_SEED = 1_000_000
"""Evaluation episodes use seeds EVAL_SEED + i, disjoint from the training seeds."""


@dataclass(frozen=True)
class EvalResult:
    """Greedy-policy results over a number of episodes."""

    episodes: int
    success_rate: float
    mean_steps: float
    """Mean steps of the successful episodes (NaN if none)."""
    mean_optimal: float
    """Mean Manhattan distance (in moves) from start to mailbox of the successful episodes."""
    mean_ratio: float
    """Mean of steps / optimal over successful episodes (1.0 = always the shortest path)."""

    def as_dict(self) -> dict:
        """Plain dict for JSON (NaN becomes None)."""
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in asdict(self).items()}


def evaluate(model, task: str, obs_mode: str, episodes: int = 200, seed: int = EVAL_SEED,
             limit: int = EPISODE_LIMIT, noise: Noise | None = None) -> EvalResult:
    """Run `episodes` greedy episodes side by side (one batched Q-network call per step).

    An episode ends at the first find or after `limit` steps; in the non-episodic task this
    measures the search for one mailbox from a fresh start. Each episode starts as the
    environment seeded with `seed + i` starts; the moves are then made for all episodes at once
    by `learner.estimates.rollouts` (the same task, step for step: `tests/test_learner_rollouts.py`), with the
    model's own (torch) Q-values on the same batch of still-searching episodes each step.

    `noise` (`flightsim.grid.Noise`): the episodes are flown in that world instead, by the Gymnasium envs
    themselves (`evaluate_noisy`), on the same starts and mailboxes.
    """
    if noise is not None:
        return evaluate_noisy(model, task, obs_mode, noise, episodes, seed, limit)
    # A seeded reset re-seeds the whole environment, so one env reset with each seed gives the starts.
    env = make_grid_env(task, obs_mode, max_episode_steps=limit)
    config = env.backend.config
    cells, boxes, optimal = [], [], []
    for i in range(episodes):
        env.reset(seed=seed + i)
        cells.append(env.backend.cell)
        boxes.append(tuple(env.backend.world.mailbox))
        optimal.append(optimal_steps(env))
    optimal = np.array(optimal, dtype=float)
    cur = Drones.start(np.array(cells), np.array(boxes, dtype=float), config)
    steps = np.full(episodes, -1)
    rows = np.arange(episodes)
    for t in range(1, limit + 1):
        if rows.size == 0:
            break
        actions = q_values(model, observe(cur, obs_mode, config)).argmax(axis=1)
        found = move(cur, actions, config, obs_mode)
        steps[rows[found]] = t
        keep = np.flatnonzero(~found)
        rows, cur = rows[keep], cur.take(keep)
    ok = steps > 0
    if ok.any():
        mean_steps, mean_opt = float(steps[ok].mean()), float(optimal[ok].mean())
        ratio = float((steps[ok] / np.maximum(optimal[ok], 1)).mean())
    else:
        mean_steps = mean_opt = ratio = float("nan")
    return EvalResult(episodes, float(ok.mean()), mean_steps, mean_opt, ratio)


def optimal_steps(env) -> int:
    """Moves on the shortest (Manhattan) path from the drone's cell to the mailbox's: the optimal path."""
    cfg = env.backend.config
    n, e = env.backend.cell
    mn, me = (int(cell_index(v, cfg)) for v in env.backend.world.mailbox)
    return abs(n - mn) + abs(e - me)


def evaluate_noisy(model, task: str, obs_mode: str, noise: Noise, episodes: int = 200, seed: int = EVAL_SEED,
                   limit: int = EPISODE_LIMIT, known_noise: bool = True) -> EvalResult:
    """`evaluate` in a noisy world: one env per episode seeded with `seed + i` (the same starts and mailboxes as
    the exact world's; the noise from its own stream), stepped side by side with one Q-network call per step.
    `known_noise=False`: the belief filters as for an exact sensor (an agent trained without noise)."""
    envs = [make_grid_env(task, obs_mode, max_episode_steps=limit, noise=noise) for _ in range(episodes)]
    obs, optimal = [], []
    for i, env in enumerate(envs):
        env.known_noise = known_noise
        obs.append(env.reset(seed=seed + i)[0])
        optimal.append(optimal_steps(env))
    optimal = np.array(optimal, dtype=float)
    steps = np.full(episodes, -1)
    live = list(range(episodes))
    cur = np.array(obs)
    for t in range(1, limit + 1):
        if not live:
            break
        actions = q_values(model, cur).argmax(axis=1)
        keep, nxt = [], []
        for k, a in zip(live, actions.tolist()):
            o, _, term, trunc, info = envs[k].step(a)
            if info["found"]:
                steps[k] = t
            elif not trunc:
                keep.append(k)
                nxt.append(o)
        live, cur = keep, np.array(nxt)
    ok = steps > 0
    if ok.any():
        return EvalResult(episodes, float(ok.mean()), float(steps[ok].mean()), float(optimal[ok].mean()),
                          float((steps[ok] / np.maximum(optimal[ok], 1)).mean()))
    return EvalResult(episodes, 0.0, float("nan"), float("nan"), float("nan"))
