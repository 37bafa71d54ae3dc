"""Finds per 1000 steps: how well a non-episodic agent keeps finding mailboxes.

Each seed is one run of the non-episodic task as `make_grid_env("non-episodic", ...)` plays it
after `reset(seed=s)`: the same start cell, the same first mailbox and the same respawned
mailboxes (the world's own random stream, a uniformly random cell centre after every find), the
greedy action every step, no time limit. All seeds are stepped together in numpy with the
batched grid engine of `learner.estimates.rollouts` (one Q-network call per step for all of them);
`tests/test_finds.py` checks the counts against the Gymnasium environment.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from flightsim.grid import random_cell
from flightsim.world import WorldConfig
from learner.estimates.rollouts import Drones, greedy_layers, move, observe, q_forward

__all__ = ["MAILBOX_SEED_OFFSET", "finds_per_1000", "summarise"]

MAILBOX_SEED_OFFSET = 1_000_003
"""`flightsim.grid.GridWorld.reset(seed)` seeds the mailbox stream with seed + this."""


class _Mailboxes:
    """One seed's mailbox stream, drawn exactly as `flightsim.world.MailboxWorld` draws it."""

    def __init__(self, seed: int, config: WorldConfig) -> None:
        self.rng = np.random.default_rng(seed + MAILBOX_SEED_OFFSET)
        self.config = config

    def next(self) -> tuple[float, float]:
        """The next mailbox: a uniformly random cell centre."""
        n, e = self.rng.integers(0, self.config.cells, size=2)
        return self.config.cell_centre(int(n)), self.config.cell_centre(int(e))


def _start(seeds: list[int], config: WorldConfig) -> tuple[Drones, list[_Mailboxes]]:
    """Start cells and first mailboxes of every seed, as the grid world's reset draws them."""
    streams = [_Mailboxes(s, config) for s in seeds]
    cells, boxes = [], []
    for s, stream in zip(seeds, streams):
        box = stream.next()
        cell = random_cell(np.random.default_rng(s), config.cells)
        centre = (config.cell_centre(cell[0]), config.cell_centre(cell[1]))
        # `MailboxWorld.spawn_away_from`: redraw while the mailbox is already found from the start.
        for _ in range(1000):
            if np.hypot(centre[0] - box[0], centre[1] - box[1]) >= config.found_radius:
                break
            box = stream.next()
        cells.append(cell)
        boxes.append(box)
    return Drones.start(np.array(cells), np.array(boxes), config), streams


def finds_per_1000(model, obs_mode: str, seeds: Iterable[int] = range(20), steps: int = 1000,
                   config: WorldConfig | None = None) -> list[int]:
    """Mailboxes the greedy agent finds in `steps` steps of the non-episodic task, one count per seed."""
    seeds = [int(s) for s in seeds]
    cfg = config or WorldConfig(respawn=True)
    layers = greedy_layers(model)
    d, streams = _start(seeds, cfg)
    finds = np.zeros(len(seeds), dtype=np.int64)
    for _ in range(steps):
        acts = q_forward(layers, observe(d, obs_mode, cfg)).argmax(axis=1)
        found = move(d, acts, cfg, obs_mode)
        if found.any():
            rows = np.flatnonzero(found)
            finds[rows] += 1
            # Respawn: the reading after the step is already to the new mailbox (the env's rule).
            d.mailbox[rows] = [streams[i].next() for i in rows]
            d.seen_range[rows] = d.true_range(cfg)[rows]
            d.restart_belief(rows, cfg)
    return [int(v) for v in finds]


def summarise(finds: list[int]) -> dict:
    """Per-seed finds with their mean, min, max and standard deviation (a plain dict for JSON)."""
    a = np.asarray(finds, dtype=float)
    return {"finds": [int(v) for v in finds], "mean": float(a.mean()), "min": int(a.min()), "max": int(a.max()),
            "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0}
