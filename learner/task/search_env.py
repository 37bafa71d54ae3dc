"""The mailbox-search task as a Gymnasium environment, independent of how a move is executed.

A backend executes one move and reports what happened (`flightsim.grid.GridWorld` does it
kinematically, the flight backend flies it over MAVLink). This module owns the task: the
observation, the reward, termination and truncation, so both backends share them.
"""

from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flightsim.grid import EPISODE_LIMIT, MoveResult, at_limit, searched_change
from flightsim.world import WorldConfig
from learner.task.observation import ObservationBuilder, check_mode
from learner.task.rewards import REWARDS, RewardSpec, check_reward, max_reward, outcome, step_reward
from protocol.actions import N_ACTIONS
from protocol.tasks import TASKS, check_task

__all__ = ["TASKS", "EPISODE_LIMIT", "Backend", "check_task", "task_step", "MailboxSearchEnv"]


class Backend(Protocol):
    """What the task needs from whatever moves the drone."""

    config: WorldConfig

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (new start cell and mailbox)."""

    @property
    def position(self) -> tuple[float, float]:
        """(north, east) metres."""

    @property
    def range(self) -> float:
        """Measured range to the current mailbox, metres."""

    def move(self, action: int) -> MoveResult:
        """Execute one move."""


def task_step(backend: Backend, action: int, steps: int, limit: int | None, episodic: bool,
              rewards: RewardSpec) -> tuple[MoveResult, float, float, bool, bool]:
    """Step `steps` of the task on one backend: (what the move did, the reward, the range change the observation
    reports, terminated, truncated). The env's step, and the batched trainer's for each of its agents."""
    res = backend.move(action)
    reached = at_limit(steps, limit)
    o = outcome(res.refused, res.range_before, res.range_after, res.found, time_limit=reached and episodic)
    terminated = episodic and res.found
    # A noisy sensor's change is between its readings (the backend's); the reward is judged on the true ranges.
    change = searched_change(res.range_before, res.range_after, res.found) if res.change is None else res.change
    return res, float(step_reward(rewards, o)), float(change), terminated, reached and not terminated


class MailboxSearchEnv(gym.Env):
    """Find the mailbox: four 1 m moves, the range as the only clue (Schroeter et al., 2022)."""

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, backend: Backend, task: str = "episodic", obs_mode: str = "paper",
                 max_episode_steps: int | None = None, render_mode: str | None = None,
                 reward: str | None = None) -> None:
        self.backend = backend
        self.task = check_task(task)
        # One reward implementation for both backends: the spec is chosen here, by name.
        self.reward = check_reward(task, reward)
        self.rewards = REWARDS[self.reward]
        self.r_max = max_reward(self.reward)
        self.builder = ObservationBuilder(check_mode(obs_mode), backend.config)
        self.obs_mode = obs_mode
        self.observation_space = self.builder.space
        self.action_space = spaces.Discrete(N_ACTIONS)
        # Episodic: the paper's 150-step limit is part of the task (it carries a reward).
        # Non-episodic: no limit unless asked (e.g. for evaluation).
        self.limit = EPISODE_LIMIT if task == "episodic" else max_episode_steps
        self.render_mode = render_mode
        self.steps = 0
        self.finds = 0
        self.known_noise = True
        """A noisy backend's belief weighs the readings with the episode's noise (False: as an exact sensor's, the
        filter an agent trained without noise knows, as the flight backend reads it)."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode; seeding makes the start cell and the mailboxes reproducible."""
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        self.backend.reset(seed)
        self.steps = 0
        self.finds = 0
        if self.known_noise and getattr(self.backend, "noise", None) is not None:
            # The belief weighs the readings with this episode's noise (the env knows it; in flight it is learnt).
            self.builder.range_sigma = self.backend.range_noise
        obs = self.builder.reset(*self.backend.position, self.backend.range)
        return obs, self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One move: reward and observation from the shared task code."""
        action = int(action)
        if not 0 <= action < N_ACTIONS:  # Discrete.contains, without its numpy conversions
            raise ValueError(f"action must be 0..{N_ACTIONS - 1}, got {action!r}")
        self.steps += 1
        res, reward, change, terminated, truncated = task_step(self.backend, action, self.steps, self.limit,
                                                               self.task == "episodic", self.rewards)
        self.finds += int(res.found)
        obs = self.builder.step(action, *self.backend.position, self.backend.range, change, res.found)
        info = self._info()
        info.update(refused=res.refused, found=res.found)
        return obs, reward, terminated, truncated, info

    def _info(self) -> dict:
        # Kept to plain numbers (SB3's DummyVecEnv deep-copies the info of every step) and to
        # discrete ones: a flown step reads the range with noise, and Gymnasium's checker asks
        # that equal seeds and actions give equal infos.
        return {"distance_bin": self.builder.discrete.d, "steps": self.steps, "finds": self.finds}

    def close(self) -> None:
        """Let the backend go (the flight backend gives the vehicle's clock back and closes its link)."""
        close = getattr(self.backend, "close", None)
        if close is not None:
            close()

    def render(self) -> str | None:
        """ANSI: one line with the cell, the range and the finds."""
        if self.render_mode == "ansi":
            d = self.builder.discrete
            return f"step {self.steps}: cell ({d.x},{d.y}) range {self.backend.range:.1f} m finds {self.finds}"
        return None
