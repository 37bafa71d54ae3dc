"""The grid task's step for a batch of agents at once, exactly as each `MailboxSearchEnv.step` does it.

Stepping the agents' Gymnasium environments one by one costs about 23 us an agent and step in
Python (the env, the backend, the world, the observation builder, the reward classes): about a
sixth of a batched run. Here the step is done agent by agent in plain Python numbers with the grid's
own rules (`flightsim.grid`: the border rule, the range, the find, the range change after a find,
its rounding, the step limit), the reward of `learner.task.rewards` and the encoding of
`learner.task.observation`: the functions `search_env.task_step` and `GridWorld.move` call, without
their layers (numpy over 4-10 agents costs more than the arithmetic: 110-200 us a step against 30).
The agents' own
environments are called for what draws random numbers: a find's respawn
(`MailboxWorld.register_find`, the world's stream) and the auto-reset after an episode
(`env.reset()`, the env's stream). So every random stream stays the environment's.
`tests/test_learner_batched_trainer.py` steps both side by side and compares observations, rewards, ends
and finds exactly; the step-for-step comparisons with SB3's DQN then cover the rest.

Only the grid backend (`learner.task.grid_env.make_grid_env`) with the observation builder's default
distance bin, in the modes other than `belief`, is done this way; `GridBatch.supports` says when, and the trainer otherwise steps
the environments themselves.
"""

from __future__ import annotations

import numpy as np

from flightsim.grid import GridWorld, at_limit, change_steps, round_bins, searched_change
from learner.task.observation import distance_bins, encode_columns
from learner.task.rewards import outcome, step_reward
from protocol.state import history_steps


class GridBatch:
    """The state the step needs (step counts, remembered changes and actions), kept beside the agents' environments."""

    def __init__(self, envs: list) -> None:
        self.envs = envs
        e0 = envs[0]
        cfg = e0.backend.config
        self.cfg = cfg
        self.mode = e0.obs_mode
        self.history = history_steps(e0.obs_mode)
        """(range change, previous action) pairs the observation holds (0, 1 or 2)."""
        # Plain Python lists and ints: the step works per agent in Python numbers.
        self.episodic = [e.task == "episodic" for e in envs]
        self.last = max(cfg.cells - 1, 1)
        self.bins = distance_bins(cfg, e0.builder.distance_bin)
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
        self.steps[k] = int(e.steps)
        self.memory[k] = e.builder.discrete.memory(self.mode)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every agent's move: (next observations, rewards, terminated, truncated, found), as env.step returns them."""
        # `task_step` on each agent's GridWorld, with its layers (the env's wrappers, the observation builder's
        # Discrete states) taken apart: the grid's own move, then the reward and the observation columns directly
        # (a batch of 4-10 agents is too small for numpy to pay).
        last, bins, history = self.last, self.bins, self.history
        n = len(self.envs)
        rows, rewards, terminated, truncated, found = [], [0.0] * n, [False] * n, [False] * n, [False] * n
        for k, a in enumerate(actions.tolist()):
            e = self.envs[k]
            grid = e.backend
            self.steps[k] += 1
            # the grid's own move (its rule once, flightsim/grid.py): a noisy world's failures and readings come
            # from its own stream, ranges true (the reward's), the change as read
            refused, before, after, hit, seen = grid.move(a)
            i, j = grid.cell
            reached = at_limit(self.steps[k], e.limit)
            rewards[k] = step_reward(e.rewards, outcome(refused, before, after, hit, reached and self.episodic[k]))
            terminated[k] = self.episodic[k] and hit
            truncated[k] = reached and not terminated[k]
            found[k] = hit
            # The observation as ObservationBuilder.step makes it (the range now reported: after a find, to the
            # next mailbox), without its Discrete states.
            if history:
                change = searched_change(before, after, hit) if seen is None else seen
                self.memory[k] = ((change_steps(change), a), *self.memory[k])[:history]
            now = grid.range if hit or seen is not None else after
            rows.append(encode_columns(i, j, round_bins(now, 1.0, bins), self.memory[k], last, bins))
        return (np.array(rows, dtype=np.float32), np.array(rewards), np.array(terminated), np.array(truncated),
                np.array(found))

    def reset(self, k: int) -> np.ndarray:
        """Agent k's auto-reset (DummyVecEnv's: no seed, the env's own stream); its first observation."""
        obs, _ = self.envs[k].reset()
        self._read(k)
        return obs
