"""The grid task's step for a batch of agents at once, exactly as each `MailboxSearchEnv.step` does it.

Stepping the agents' Gymnasium environments one by one costs about 23 us an agent and step in
Python (the env, the backend, the world, the observation builder, the reward classes): about a
sixth of a batched run. Here the common step (a move, the range, the reward, the observation) is
done for all agents together with the same float64 arithmetic in the same order (the range with
`math.hypot` per agent, as `MailboxWorld.range_to` computes it), and the agents' own environments
are called for what draws random numbers: a find's respawn (`MailboxWorld.register_find`, the
world's stream) and the auto-reset after an episode (`env.reset()`, the env's stream). So every
random stream stays the environment's. `tests/test_batched_trainer.py` steps both side by side
and compares observations, rewards, ends and finds exactly; the step-for-step comparisons with
SB3's DQN then cover the rest.

Only the grid backend (`learner.task.grid_env.make_grid_env`) with the observation builder's default
distance bin, in the modes other than `belief`, is done this way; `GridBatch.supports` says when, and the trainer otherwise steps
the environments themselves.
"""

from __future__ import annotations

import math

import numpy as np

from flightsim.grid import GridWorld
from learner.task.observation import change_steps, distance_bins, encode_values
from protocol.actions import MOVES
from protocol.state import history_steps



class GridBatch:
    """The state the step needs (cells, mailboxes, step counts), kept beside the agents' environments."""

    def __init__(self, envs: list) -> None:
        self.envs = envs
        e0 = envs[0]
        cfg = e0.backend.config
        self.cfg = cfg
        self.mode = e0.obs_mode
        self.history = history_steps(e0.obs_mode)
        """(range change, previous action) pairs the observation holds (0, 1 or 2)."""
        # Plain Python lists and ints: the step works per agent in Python floats.
        self.episodic = [e.task == "episodic" for e in envs]
        self.limit = [e.limit if e.limit is not None else -1 for e in envs]
        self.last = max(cfg.cells - 1, 1)
        self.bins = distance_bins(cfg, e0.builder.distance_bin)
        self.spec = [e.rewards for e in envs]
        self.cell: list[tuple[int, int]] = [(0, 0)] * len(envs)
        self.steps = [0] * len(envs)
        self.memory: list[tuple[tuple[int, int], ...]] = [()] * len(envs)
        """Per agent, the (change, action) pairs its observation holds, the latest first."""
        for k in range(len(envs)):
            self._read(k)

    @staticmethod
    def supports(envs: list) -> bool:
        """True when every env is the grid task with one observation mode and the default distance bin, and the mode
        is not `belief` (its filter is numpy over every cell, per env: the envs step it themselves)."""
        return (all(isinstance(e.backend, GridWorld) for e in envs) and len({e.obs_mode for e in envs}) == 1
                and all(e.builder.distance_bin == 1.0 for e in envs) and envs[0].obs_mode != "belief")

    def _read(self, k: int) -> None:
        """Take agent k's state from its environment (after a reset)."""
        e = self.envs[k]
        self.cell[k] = (int(e.backend.cell[0]), int(e.backend.cell[1]))
        self.steps[k] = int(e.steps)
        self.memory[k] = e.builder.discrete.memory(self.mode)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every agent's move: (next observations, rewards, terminated, truncated, found), as env.step returns them."""
        # Plain Python floats per agent (numpy's per-call cost on 5-row arrays would exceed the work).
        c, n_cells, radius = self.cfg.cell, self.cfg.cells, self.cfg.found_radius
        last, bins, history = self.last, self.bins, self.history
        n = len(self.envs)
        rows, rewards, terminated, truncated, found = [], [0.0] * n, [False] * n, [False] * n, [False] * n
        for k, a in enumerate(actions.tolist()):
            world = self.envs[k].backend.world
            spec = self.spec[k]
            self.steps[k] += 1
            i, j = self.cell[k]
            box = world.mailbox
            # GridWorld.move: the range before, a refused move outside the square, a find below the radius.
            before = math.hypot((i + 0.5) * c - box[0], (j + 0.5) * c - box[1])
            dn, de = MOVES[a]
            ti, tj = i + dn, j + de
            refused = not (0 <= ti < n_cells and 0 <= tj < n_cells)
            if refused:
                after, hit = before, False
            else:
                i, j = ti, tj
                self.cell[k] = (i, j)
                after = math.hypot((i + 0.5) * c - box[0], (j + 0.5) * c - box[1])
                hit = after < radius
                if hit:
                    world.register_find()  # the world's own respawn (non-episodic)
            at_limit = self.limit[k] >= 0 and self.steps[k] >= self.limit[k]
            # learner.task.rewards.outcome and step_reward, term by term in their order.
            r = spec.step
            if refused:
                r += spec.outside
            else:
                closer = hit or after < before
                r += spec.closer if closer else 0.0
                r += spec.farther if (not closer and after > before) else 0.0
                r += spec.found if hit else 0.0
            if at_limit and self.episodic[k] and not hit:
                r += spec.time_limit
            rewards[k] = r
            # The observation (learner.task.observation.discretise, encode), with the range now reported:
            # after a find it is to the new mailbox, the change the one to the mailbox that was found.
            change = -before if hit else after - before
            box = world.mailbox
            north, east = (i + 0.5) * c, (j + 0.5) * c
            now = math.hypot(north - box[0], east - box[1]) if hit else after
            x = min(max(math.floor(north / c), 0), n_cells - 1)
            y = min(max(math.floor(east / c), 0), n_cells - 1)
            d = min(max(int(round(now / 1.0)), 0), bins)
            if history:
                # ObservationBuilder.step: this step's (change, action) first, then what is kept of the steps before.
                self.memory[k] = ((change_steps(change), a), *self.memory[k])[:history]
            rows.append(encode_values(x, y, d, self.memory[k], last, bins))
            terminated[k] = self.episodic[k] and hit
            truncated[k] = at_limit and not terminated[k]
            found[k] = hit
        return (np.array(rows, dtype=np.float32), np.array(rewards), np.array(terminated), np.array(truncated),
                np.array(found))

    def reset(self, k: int) -> np.ndarray:
        """Agent k's auto-reset (DummyVecEnv's: no seed, the env's own stream); its first observation."""
        obs, _ = self.envs[k].reset()
        self._read(k)
        return obs
