"""The grid backend environments, registered with Gymnasium on import of `learner`."""

from __future__ import annotations

from flightsim.grid import GridWorld, Noise
from flightsim.world import WorldConfig
from learner.task.search_env import MailboxSearchEnv


def make_grid_env(task: str = "episodic", obs_mode: str = "paper", world: WorldConfig | None = None,
                  max_episode_steps: int | None = None, render_mode: str | None = None,
                  reward: str | None = None, noise: Noise | None = None) -> MailboxSearchEnv:
    """The mailbox search on the kinematic grid world; `reward` names a `learner.task.rewards.REWARDS` entry (default: the paper's);
    `noise`: range-sensor noise and move failures (`flightsim.grid.Noise`; default an exact world)."""
    config = world or WorldConfig(respawn=(task == "non-episodic"))
    if task == "non-episodic" and not config.respawn:
        raise ValueError("the non-episodic task needs a world with respawn=True")
    return MailboxSearchEnv(GridWorld(config, noise=noise), task, obs_mode, max_episode_steps, render_mode, reward)
