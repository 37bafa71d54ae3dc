"""Finds per 1000 steps: how well a non-episodic agent keeps finding mailboxes.

Each seed is one run of the non-episodic task as `make_grid_env("non-episodic", ...)` plays it
after `reset(seed=s)`: the same start cell, the same first mailbox and the same respawned
mailboxes (the world's own random stream, a uniformly random cell centre after every find), the
greedy action every step, no time limit (each seed's start and respawns come from a
`flightsim.grid.GridWorld` reset with it, as the env's). All seeds are stepped together in numpy with the
batched grid engine of `learner.estimates.rollouts` (one Q-network call per step for all of them);
`tests/test_learner_finds.py` checks the counts against the Gymnasium environment.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

import numpy as np

from flightsim.grid import GridWorld, Noise
from flightsim.world import WorldConfig
from learner.estimates.rollouts import Drones, greedy_layers, move, observe, q_forward

__all__ = ["finds_per_1000", "finds_noisy", "summarise"]


def _start(seeds: list[int], config: WorldConfig) -> tuple[Drones, list[GridWorld]]:
    """Start cells and first mailboxes of every seed: a grid world reset with the seed, as the env's reset does."""
    worlds = [GridWorld(config, s) for s in seeds]
    cells = np.array([w.cell for w in worlds])
    boxes = np.array([w.world.mailbox for w in worlds], dtype=float)
    return Drones.start(cells, boxes, config), worlds


def finds_per_1000(model, obs_mode: str, seeds: Iterable[int] = range(20), steps: int = 1000,
                   config: WorldConfig | None = None, noise: Noise | None = None) -> list[int]:
    """Mailboxes the greedy agent finds in `steps` steps of the non-episodic task, one count per seed
    (`noise`: in that world, by the Gymnasium envs themselves, `finds_noisy`)."""
    seeds = [int(s) for s in seeds]
    if noise is not None:
        return finds_noisy(model, obs_mode, seeds, steps, noise)
    cfg = config or WorldConfig(respawn=True)
    layers = greedy_layers(model)
    # The world's own respawn after a find (the non-episodic task's), whatever the config given says.
    d, worlds = _start(seeds, replace(cfg, respawn=True))
    finds = np.zeros(len(seeds), dtype=np.int64)
    for _ in range(steps):
        acts = q_forward(layers, observe(d, obs_mode, cfg)).argmax(axis=1)
        found = move(d, acts, cfg, obs_mode)
        if found.any():
            rows = np.flatnonzero(found)
            finds[rows] += 1
            # Respawn: the reading after the step is already to the new mailbox (the env's rule).
            for i in rows:
                worlds[i].world.register_find()
            d.mailbox[rows] = [worlds[i].world.mailbox for i in rows]
            d.seen_range[rows] = d.true_range(cfg)[rows]
            d.restart_belief(rows, cfg)
    return [int(v) for v in finds]


def summarise(finds: list[int]) -> dict:
    """Per-seed finds with their mean, min, max and standard deviation (a plain dict for JSON)."""
    a = np.asarray(finds, dtype=float)
    return {"finds": [int(v) for v in finds], "mean": float(a.mean()), "min": int(a.min()), "max": int(a.max()),
            "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0}


def finds_noisy(model, obs_mode: str, seeds: list[int], steps: int, noise: Noise, known_noise: bool = True) -> list[int]:
    """`finds_per_1000` in a noisy world: one non-episodic env per seed (the same start and mailbox streams as
    the exact world's, the noise from its own stream), stepped side by side with one Q-network call per step
    (`known_noise=False`: a belief filters as for an exact sensor)."""
    from learner.policy import q_values
    from learner.task.grid_env import make_grid_env

    envs = [make_grid_env("non-episodic", obs_mode, noise=noise) for _ in seeds]
    for env in envs:
        env.known_noise = known_noise
    obs = np.array([env.reset(seed=s)[0] for env, s in zip(envs, seeds)])
    for _ in range(steps):
        actions = q_values(model, obs).argmax(axis=1)
        obs = np.array([env.step(a)[0] for env, a in zip(envs, actions.tolist())])
    return [int(env.finds) for env in envs]
