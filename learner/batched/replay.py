"""The batched trainer's replay buffers: one per agent, stacked, with SB3's fields, in one array.

SB3's `ReplayBuffer` keeps observations, next observations, actions, rewards, dones and timeouts
apart; here each agent's transition is one float32 row `[obs, next obs, action, reward, done,
timeout]` (an action 0..3 is exact in float32), so a batch of every agent's sampled rows is one
gather instead of six. `fields` are views of the columns under SB3's names.
"""

from __future__ import annotations

import numpy as np


class StackedReplay:
    """(agents, capacity) transitions; `fields[name]` are views (obs/next (A, cap, d), the rest (A, cap))."""

    def __init__(self, n_agents: int, capacity: int, obs_dim: int) -> None:
        d = obs_dim
        self.d = d
        self.rows = np.zeros((n_agents, capacity, 2 * d + 4), dtype=np.float32)
        self.fields = {"obs": self.rows[:, :, :d], "next": self.rows[:, :, d:2 * d], "act": self.rows[:, :, 2 * d],
                       "rew": self.rows[:, :, 2 * d + 1], "done": self.rows[:, :, 2 * d + 2],
                       "timeout": self.rows[:, :, 2 * d + 3]}

    def __getitem__(self, name: str) -> np.ndarray:
        return self.fields[name]

    def sample(self, ar: np.ndarray, inds: np.ndarray) -> tuple[np.ndarray, ...]:
        """(obs, next, act int64, rew, done, timeout) of rows `inds` (A, batch) of every agent, contiguous."""
        rows, d = self.rows[ar, inds], self.d
        return (np.ascontiguousarray(rows[..., :d]), np.ascontiguousarray(rows[..., d:2 * d]),
                rows[..., 2 * d].astype(np.int64), rows[..., 2 * d + 1], rows[..., 2 * d + 2], rows[..., 2 * d + 3])
