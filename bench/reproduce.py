"""Wall time of the paper's full protocol: `xdrone reproduce --jobs 2` against the plain way.

The plain way is what a user writes without thinking about speed: one process, one
environment made with `gym.make` (with its checker wrappers), SB3's `DQN("MlpPolicy", ...)`
with torch's default threads, the same Q-value probes, agents one after another.
Both sides run the same protocol: 2 tasks x N agents x STEPS time steps.

Run: .venv/bin/python bench/reproduce.py [--steps 35000] [--seeds 0,1,2,3,4]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def plain(seeds: list[int], steps: int, obs: str) -> float:
    """Train every agent in this process, SB3 defaults, no tuning."""
    import gymnasium as gym
    from stable_baselines3 import DQN

    import learner  # noqa: F401
    from learner.dqn_config import PAPER, PROBE_INTERVAL
    from learner.probes import QProbeCallback, default_probes, probe_observations

    t0 = time.perf_counter()
    for env_id, episodic in (("xdrone/MailboxEpisodic-v0", True), ("xdrone/MailboxNonEpisodic-v0", False)):
        for seed in seeds:
            env = gym.make(env_id, obs_mode=obs)
            cfg = env.unwrapped.backend.config
            probes = default_probes(cfg)
            starts = int(round(steps * PAPER.learning_starts / PAPER.total_timesteps))
            cb = QProbeCallback(probes, probe_observations(probes, obs, cfg), episodic, PROBE_INTERVAL, starts)
            model = DQN("MlpPolicy", env, learning_rate=PAPER.learning_rate, learning_starts=starts, seed=seed, verbose=0)
            model.learn(steps, callback=cb)
    return time.perf_counter() - t0


def ours(seeds: list[int], steps: int, obs: str, jobs: int) -> float:
    """The whole `xdrone reproduce` (training, logs, 200-episode evaluation, figures)."""
    from xdrone.commands.reproduce import reproduce

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        reproduce(Path(tmp), seeds, [obs], steps if steps != 35_000 else None, jobs, quiet=True)
        return time.perf_counter() - t0


def main() -> None:
    """Run both and print the figures and the ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=35_000)
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--obs", default="paper")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    agents = 2 * len(seeds)
    print(f"protocol: 2 tasks x {len(seeds)} agents x {args.steps} steps ({args.obs} observation)")
    t_ours = ours(seeds, args.steps, args.obs, args.jobs)
    print(f"xdrone reproduce --jobs {args.jobs}: {t_ours:7.1f} s  ({agents * args.steps / t_ours:,.0f} steps/s, "
          f"incl. evaluation and figures)")
    t_plain = plain(seeds, args.steps, args.obs)
    print(f"plain SB3, one process:   {t_plain:7.1f} s  ({agents * args.steps / t_plain:,.0f} steps/s, training only)")
    print(f"speed-up: {t_plain / t_ours:.2f}x   (targets: under 120 s and at least 2.5x)")


if __name__ == "__main__":
    main()
