"""The grid task's step for a batch of agents at once, exactly as each `MailboxSearchEnv.step` does it.

Stepping the agents' Gymnasium environments one by one costs about 23 us an agent and step in
Python (the env, the backend, the world, the observation builder, the reward classes): about a
sixth of a batched run. Here the common step is done for all agents together by the grid's own
rules in numpy (`flightsim.grid.move_batch`, the range change and rounding of `flightsim.grid`, the
reward of `learner.task.rewards` on stacked specs, the encoding of `learner.task.observation`), the
same functions the env calls for one agent, with the same float64 arithmetic. The agents' own
environments are called for what draws random numbers: a find's respawn
(`MailboxWorld.register_find`, the world's stream) and the auto-reset after an episode
(`env.reset()`, the env's stream). So every random stream stays the environment's.
`tests/test_batched_trainer.py` steps both side by side and compares observations, rewards, ends
and finds exactly; the step-for-step comparisons with SB3's DQN then cover the rest.

Only the grid backend (`learner.task.grid_env.make_grid_env`) with the observation builder's default
distance bin, in the modes other than `belief`, is done this way; `GridBatch.supports` says when, and the trainer otherwise steps
the environments themselves.
"""

from __future__ import annotations

import numpy as np

from flightsim.grid import GridWorld, at_limit, centre_range, change_steps, move_batch, range_bins, searched_change
from learner.task.observation import distance_bins, encode_rows
from learner.task.rewards import outcome, stacked, step_reward
from protocol.state import history_steps

NO_LIMIT = np.iinfo(np.int64).max
"""The step limit of an agent without one (the non-episodic task)."""


class GridBatch:
    """The state the step needs (cells, mailboxes, step counts, memory), kept beside the agents' environments."""

    def __init__(self, envs: list) -> None:
        self.envs = envs
        e0 = envs[0]
        cfg = e0.backend.config
        self.cfg = cfg
        self.mode = e0.obs_mode
        self.history = history_steps(e0.obs_mode)
        """(range change, previous action) pairs the observation holds (0, 1 or 2)."""
        n = len(envs)
        self.episodic = np.array([e.task == "episodic" for e in envs])
        self.limit = np.array([e.limit if e.limit is not None else NO_LIMIT for e in envs], dtype=np.int64)
        self.last = max(cfg.cells - 1, 1)
        self.bins = distance_bins(cfg, e0.builder.distance_bin)
        self.spec = stacked([e.rewards for e in envs])
        self.cell = np.zeros((n, 2), dtype=np.int64)
        self.mailbox = np.zeros((n, 2))
        self.steps = np.zeros(n, dtype=np.int64)
        self.delta = np.zeros((n, self.history), dtype=np.int64)
        """Per agent, the range changes (decimetres) its observation holds, the latest first; `prev` the actions."""
        self.prev = np.full((n, self.history), -1, dtype=np.int64)
        for k in range(n):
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
        self.cell[k] = e.backend.cell
        self.mailbox[k] = e.backend.world.mailbox
        self.steps[k] = e.steps
        for h, (delta, prev) in enumerate(e.builder.discrete.memory(self.mode)):
            self.delta[k, h], self.prev[k, h] = delta, prev

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every agent's move: (next observations, rewards, terminated, truncated, found), as env.step returns them."""
        cfg = self.cfg
        actions = np.asarray(actions, dtype=np.int64)
        self.steps += 1
        self.cell, m = move_batch(self.cell, self.mailbox, actions, cfg)
        for k in np.flatnonzero(m.found):
            world = self.envs[k].backend.world
            world.register_find()  # the world's own respawn (non-episodic)
            self.mailbox[k] = world.mailbox
        limit = at_limit(self.steps, self.limit)
        rewards = step_reward(self.spec, outcome(m.refused, m.before, m.after, m.found, limit & self.episodic))
        # The observation, with the range now reported (after a find, to the next mailbox).
        now = centre_range(self.cell[:, 0], self.cell[:, 1], self.mailbox[:, 0], self.mailbox[:, 1], cfg.cell)
        if self.history:
            # ObservationBuilder.step: this step's (change, action) first, then what is kept of the steps before.
            delta = change_steps(searched_change(m.before, m.after, m.found)).astype(np.int64)
            self.delta = np.concatenate([delta[:, None], self.delta[:, :-1]], axis=1)
            self.prev = np.concatenate([actions[:, None], self.prev[:, :-1]], axis=1)
        memory = [(self.delta[:, h], self.prev[:, h]) for h in range(self.history)]
        obs = encode_rows(self.cell[:, 0], self.cell[:, 1], range_bins(now, cfg), memory, self.last, self.bins)
        terminated = self.episodic & m.found
        truncated = limit & ~terminated
        return obs, rewards, terminated, truncated, m.found

    def reset(self, k: int) -> np.ndarray:
        """Agent k's auto-reset (DummyVecEnv's: no seed, the env's own stream); its first observation."""
        obs, _ = self.envs[k].reset()
        self._read(k)
        return obs
