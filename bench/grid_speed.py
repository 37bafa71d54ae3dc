"""Steps per second of the batched trainer and of plain SB3 training, the two users of the grid step.

- batched: `learner.batched.dqn.train_agents_batched` on 2 tasks x `--agents` agents in one process, one thread,
  training only (probes and `estimators.npz` included, as the project trains); agent steps per second.
- sb3: the plain way (`bench/reproduce.py`'s `plain`): `gym.make` of the registered grid env (N = 1, with its
  checker wrappers), SB3's `DQN("MlpPolicy", ...)`, the Q-value probes; one agent at a time, one thread.
- train_agent: the project's own SB3 path (`learner.dqn.train.train_agent`, with the training-estimates recorder).

Steps per second of CPU time (the process's, one thread), so that other work on a shared machine counts
less than in wall time; the median and the best of `--repeats` runs, the runs of the three interleaved (a shared
machine's load drifts: on two busy cores single runs spread by 15 %, and the best run is the steadiest figure).
Then the grid step alone: microseconds of `MailboxSearchEnv.step` (N = 1) and of the batched trainer's
`GridBatch.step` over 4 and 10 agents (best of 3 runs of random moves).

Run: .venv/bin/python bench/grid_speed.py [--steps 6000] [--agents 2] [--repeats 3] [--obs history]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def batched(steps: int, agents: int, obs: str) -> float:
    """Agent steps per second of the batched trainer."""
    from learner.batched.dqn import train_agents_batched
    from learner.dqn.jobs import Job

    with tempfile.TemporaryDirectory() as tmp:
        jobs = [Job(task, obs, seed, Path(tmp) / f"{task}-{seed}", steps)
                for task in ("episodic", "non-episodic") for seed in range(agents)]
        t0 = time.process_time()
        train_agents_batched(jobs)
        return len(jobs) * steps / (time.process_time() - t0)


def sb3(steps: int, obs: str) -> float:
    """Steps per second of plain SB3 training on the registered env (one episodic, one non-episodic agent)."""
    import gymnasium as gym
    from stable_baselines3 import DQN

    import learner  # noqa: F401
    from learner.dqn.config import PAPER, PROBE_INTERVAL
    from learner.dqn.probes import QProbeCallback, default_probes, probe_observations

    t0 = time.process_time()
    for env_id, episodic in (("xdrone/MailboxEpisodic-v0", True), ("xdrone/MailboxNonEpisodic-v0", False)):
        env = gym.make(env_id, obs_mode=obs)
        cfg = env.unwrapped.backend.config
        probes = default_probes(cfg)
        starts = int(round(steps * PAPER.learning_starts / PAPER.total_timesteps))
        cb = QProbeCallback(probes, probe_observations(probes, obs, cfg), episodic, PROBE_INTERVAL, starts)
        DQN("MlpPolicy", env, learning_rate=PAPER.learning_rate, learning_starts=starts, seed=0, verbose=0).learn(
            steps, callback=cb)
    return 2 * steps / (time.process_time() - t0)


def train_agent(steps: int, obs: str) -> float:
    """Steps per second of the project's SB3 trainer (the training-estimates recorder included)."""
    from learner.dqn.train import train_agent as train

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.process_time()
        for task in ("episodic", "non-episodic"):
            train(task, obs, 0, Path(tmp) / task, steps=steps)
        return 2 * steps / (time.process_time() - t0)


def step_micros(mode: str, agents: int, steps: int = 5000) -> float:
    """Microseconds of one grid step: the env's (agents = 0) or GridBatch's over `agents` agents (random moves)."""
    import numpy as np

    from learner.batched.grid import GridBatch
    from learner.task.grid_env import make_grid_env

    rng = np.random.default_rng(0)
    if agents == 0:
        env = make_grid_env("episodic", mode)
        env.reset(seed=0)
        t0 = time.process_time()
        for a in rng.integers(0, 4, steps).tolist():
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        return (time.process_time() - t0) / steps * 1e6
    envs = [make_grid_env(task, mode) for task in ("episodic", "non-episodic") for _ in range(agents // 2)]
    for i, e in enumerate(envs):
        e.reset(seed=i)
    grid = GridBatch(envs)
    t0 = time.process_time()
    for actions in rng.integers(0, 4, (steps, len(envs))):
        _, _, terminated, truncated, _ = grid.step(actions)
        for k in np.flatnonzero(terminated | truncated):
            grid.reset(k)
    return (time.process_time() - t0) / steps * 1e6


def main() -> None:
    """Time the three, interleaved, and print the medians."""
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--agents", type=int, default=2, help="agents per task in the batched run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--obs", default="history")
    args = ap.parse_args()
    torch.set_num_threads(1)
    runs: dict[str, list[float]] = {"batched": [], "sb3": [], "train_agent": []}
    for _ in range(args.repeats):
        runs["batched"].append(batched(args.steps, args.agents, args.obs))
        runs["sb3"].append(sb3(args.steps, args.obs))
        runs["train_agent"].append(train_agent(args.steps, args.obs))
    print(f"{args.obs} observation, {args.steps} steps an agent, {args.repeats} runs:")
    for name, label in (("batched", f"batched trainer ({2 * args.agents} agents)"), ("sb3", "plain SB3 (env at N = 1)"),
                        ("train_agent", "train_agent (SB3 + recorder)")):
        v = runs[name]
        print(f"  {label:30s} median {statistics.median(v):6,.0f}  best {max(v):6,.0f} steps/s"
              f"  (runs: {', '.join(f'{x:,.0f}' for x in v)})")
    micros = {n: min(step_micros(args.obs, n) for _ in range(3)) for n in (0, 4, 10)}
    print(f"  grid step: env {micros[0]:.1f} us, GridBatch 4 agents {micros[4]:.1f} us, 10 agents {micros[10]:.1f} us")


if __name__ == "__main__":
    main()
