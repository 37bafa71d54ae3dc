"""Ground truth for success estimates: states of the grid task and what really happens from them.

Two sets of states:
- on-policy: where the agent's own greedy policy goes. Episodic: fresh episodes (random start
  and mailbox, as the environment draws them), one decision drawn uniformly from each episode.
  Non-episodic: continuing runs with respawns, one decision drawn uniformly from each run's
  first `run_steps` steps.
- off-policy: random start and mailbox, then 1 to 5 random moves, so that states the policy
  would not visit (and outcomes that vary) are in the set too.

At each state every action is taken, then the greedy policy with the steps left (episodic:
150 minus the steps used; non-episodic: success = the next find within 150 steps). Where the
outcome is random (move failures `sigma` > 0, range noise > 0) each (state, action) is rolled
out `repeats` times and the truth is the share of successes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightsim.world import WorldConfig
from learner.task.belief import from_readings
from learner.estimates.rollouts import FIELDS, Drones, action_outcome_stats, move, observe, q_forward
from flightsim.grid import EPISODE_LIMIT, centre

RUN_STEPS = 300
"""Non-episodic on-policy runs: decisions are drawn from the first this many steps."""
MAX_RANDOM_MOVES = 5


@dataclass
class States:
    """A set of decision states: the drones as they are, the steps left, the readings since the last find."""

    kind: str
    drones: Drones
    step: np.ndarray
    """Steps already taken in the episode (episodic) or the run (non-episodic)."""
    steps_left: np.ndarray
    history: list[np.ndarray]
    """Per state, the (north, east, range) readings since the episode began or the last find, the current one last."""

    def __len__(self) -> int:
        return len(self.step)


def _random_cells(n: int, config: WorldConfig, rng: np.random.Generator) -> np.ndarray:
    return rng.integers(0, config.cells, size=(n, 2))


def _centres(cells: np.ndarray, config: WorldConfig) -> np.ndarray:
    return centre(np.asarray(cells), config.cell)


def _starts(n: int, config: WorldConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Start cells and mailboxes as the environment draws them: uniform, the mailbox not on the start."""
    cells = _random_cells(n, config, rng)
    boxes = _random_cells(n, config, rng)
    same = np.all(boxes == cells, axis=1)
    while same.any():
        boxes[same] = _random_cells(int(same.sum()), config, rng)
        same = np.all(boxes == cells, axis=1)
    return cells, _centres(boxes, config)


def on_policy(layers: list, task: str, mode: str, config: WorldConfig, n: int, rng: np.random.Generator,
              sigma: float = 0.0, range_noise: float = 0.0, run_steps: int = RUN_STEPS) -> States:
    """`n` decision states drawn from the greedy policy's own flights (see the module docstring)."""
    episodic = task == "episodic"
    horizon = EPISODE_LIMIT if episodic else run_steps
    cells, boxes = _starts(n, config, rng)
    d = Drones.start(cells, boxes, config, range_noise, rng)
    # Episodic: the decision is drawn among the episode's decisions, so its length must be known first.
    snaps: list[Drones] = []
    seg = np.zeros(n, dtype=np.int64)
    segs: list[np.ndarray] = []
    reads = np.zeros((horizon + 1, n, 3))
    end = np.full(n, horizon)
    alive = np.ones(n, dtype=bool)
    for t in range(horizon):
        snaps.append(d.take(np.arange(n), belief=False))  # the belief is rebuilt from the readings below
        segs.append(seg.copy())
        reads[t] = np.column_stack([_centres(d.cell, config), d.seen_range])
        acts = q_forward(layers, observe(d, mode, config)).argmax(axis=1)
        found = move(d, acts, config, mode, sigma, range_noise, rng)
        if episodic:
            newly = found & alive
            end[newly] = t + 1
            alive &= ~found
        elif found.any():
            rows = np.flatnonzero(found)
            d.mailbox[rows] = _centres(_random_cells(len(rows), config, rng), config)
            d.seen_range[rows] = d.read_range(config, range_noise, rng)[rows]
            d.restart_belief(rows, config)
            seg[rows] = t + 1
    pick = (rng.random(n) * end).astype(np.int64)
    rows = np.arange(n)
    state = Drones(*(None if name == "belief" or getattr(snaps[0], name) is None
                     else np.stack([getattr(snaps[t], name)[i] for i, t in enumerate(pick)]) for name in FIELDS))
    start = np.array([segs[t][i] for i, t in enumerate(pick)])
    history = [reads[start[i]:pick[i] + 1, i].copy() for i in rows]
    if mode == "belief":
        state.belief = np.stack([from_readings(h, config) for h in history])
    left = EPISODE_LIMIT - pick if episodic else np.full(n, EPISODE_LIMIT)
    return States("on-policy", state, pick, left, history)


def off_policy(task: str, mode: str, config: WorldConfig, n: int, rng: np.random.Generator,
               range_noise: float = 0.0) -> States:
    """`n` states after 1 to 5 random moves from a random start (none of which found the mailbox)."""
    cells, boxes = _starts(n, config, rng)
    d = Drones.start(cells, boxes, config, range_noise, rng)
    if mode == "belief":
        d.ensure_belief(config)
    k = rng.integers(1, MAX_RANDOM_MOVES + 1, size=n)
    reads = [[(*_centres(d.cell[i], config), d.seen_range[i])] for i in range(n)]
    for t in range(MAX_RANDOM_MOVES):
        rows = np.flatnonzero(k > t)
        sub = d.take(rows)
        found = move(sub, rng.integers(0, 4, size=len(rows)), config, mode, 0.0, range_noise, rng)
        # A random move onto the mailbox would end the search: such a state is drawn again from scratch.
        for name in FIELDS:
            if getattr(d, name) is not None:  # the belief's counts exist in the belief mode only
                getattr(d, name)[rows] = getattr(sub, name)
        for j, i in enumerate(rows):
            reads[i].append((*_centres(d.cell[i], config), d.seen_range[i]))
        if found.any():
            redo = rows[found]
            c2, b2 = _starts(len(redo), config, rng)
            fresh = Drones.start(c2, b2, config, range_noise, rng)
            for name in FIELDS:
                if name != "belief" and getattr(d, name) is not None:  # the belief restarts from the fresh reading
                    getattr(d, name)[redo] = getattr(fresh, name)
            d.restart_belief(redo, config)
            for j, i in enumerate(redo):
                reads[i] = [(*_centres(d.cell[i], config), d.seen_range[i])]
            k[redo] = 0
    step = np.array([len(r) - 1 for r in reads])
    left = EPISODE_LIMIT - step if task == "episodic" else np.full(n, EPISODE_LIMIT)
    return States("off-policy", d, step, left, [np.array(r) for r in reads])


def outcomes(layers: list, mode: str, config: WorldConfig, states: States, repeats: int = 1, sigma: float = 0.0,
             range_noise: float = 0.0, rng: np.random.Generator | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The truth per (state, action): success rate, mean steps to the find of the successes, and their standard error."""
    return action_outcome_stats(layers, mode, config, states.drones.take(np.arange(len(states))), states.steps_left,
                                repeats, sigma, range_noise, rng)
