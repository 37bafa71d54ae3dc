"""Wall time of the paper's full protocol: `xdrone reproduce` (batched trainer) against the plain way.

The plain way is what a user writes without thinking about speed: one process, one
environment made with `gym.make` (with its checker wrappers), SB3's `DQN("MlpPolicy", ...)`
with torch's default threads, the same Q-value probes, agents one after another.
Both sides run the same protocol: 2 tasks x N agents x STEPS time steps. Ours is the whole
`xdrone reproduce` (training, logs, 200-episode evaluation, figures) with the batched trainer
(`learner.batched.dqn`); `--trainer sb3` measures it with one SB3 DQN per agent instead, and
`--also-sb3` adds that as a line; the batched trainer's training alone (no evaluation, audit or
figures, like the plain side) is a line too.

Ours is the command itself, `xdrone reproduce --trainer T`, run as a subprocess, start-up included.
On a tree whose `xdrone reproduce` has no `--trainer` option, it falls back to calling the command's
`reproduce()` in this process with `learner.experiments.reproduce.run_all` replaced by
`learner.experiments.batched_reproduce.run_all_batched` (the call the option makes).

Run: .venv/bin/python bench/reproduce.py [--steps 35000] [--seeds 0,1,2,3,4] [--trainer batched|sb3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def plain(seeds: list[int], steps: int, obs: str) -> float:
    """Train every agent in this process, SB3 defaults, no tuning."""
    import gymnasium as gym
    from stable_baselines3 import DQN

    import learner  # noqa: F401
    from learner.dqn.config import PAPER, PROBE_INTERVAL
    from learner.dqn.probes import QProbeCallback, default_probes, probe_observations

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


def _train_chunk(jobs: list) -> int:
    """Worker: train a chunk of jobs with the batched trainer (what run_all_batched does before evaluating)."""
    from learner.batched.dqn import train_agents_batched

    return len(train_agents_batched(jobs))


def batched_training(seeds: list[int], steps: int, obs: str, jobs: int) -> float:
    """Training alone with the batched trainer, `jobs` worker processes, as the project trains (probes, estimates)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from learner.experiments.batched_reproduce import chunks
    from learner.experiments.reproduce import one_blas_thread, plan

    with tempfile.TemporaryDirectory() as tmp:
        parts = chunks(plan(Path(tmp), seeds, [obs], steps if steps != 35_000 else None), jobs)
        t0 = time.perf_counter()
        with one_blas_thread(), ProcessPoolExecutor(max_workers=len(parts), mp_context=mp.get_context("spawn")) as pool:
            assert sum(pool.map(_train_chunk, parts)) == 2 * len(seeds)
        return time.perf_counter() - t0


def _cli_has_trainer() -> bool:
    """True once `xdrone reproduce` accepts --trainer."""
    import argparse as ap

    from xdrone.commands import reproduce as cmd

    p = ap.ArgumentParser()
    cmd.add_arguments(p)
    return any("--trainer" in a.option_strings for a in p._actions)


def ours(seeds: list[int], steps: int, obs: str, jobs: int, trainer: str) -> tuple[float, str]:
    """The whole `xdrone reproduce` with `trainer`; (wall seconds, how it was run)."""
    with tempfile.TemporaryDirectory() as tmp:
        if _cli_has_trainer():
            cmd = [sys.executable, "-m", "xdrone.cli", "reproduce", "--trainer", trainer, "--jobs", str(jobs),
                   "--seeds", ",".join(map(str, seeds)), "--obs", obs, "--out", str(Path(tmp) / "r")]
            if steps != 35_000:
                cmd += ["--steps", str(steps)]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            return time.perf_counter() - t0, f"`xdrone reproduce --trainer {trainer} --jobs {jobs}` (subprocess)"
        import learner.experiments.reproduce as rp
        from xdrone.commands.reproduce import reproduce

        original = rp.run_all
        if trainer == "batched":
            from learner.experiments.batched_reproduce import run_all_batched

            rp.run_all = run_all_batched  # reproduce() imports run_all from learner.experiments.reproduce at call time
        try:
            t0 = time.perf_counter()
            reproduce(Path(tmp), seeds, [obs], steps if steps != 35_000 else None, jobs, quiet=True)
            return time.perf_counter() - t0, f"xdrone reproduce ({trainer} trainer, --jobs {jobs}, in-process)"
        finally:
            rp.run_all = original


def main() -> None:
    """Run both and print the figures and the ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=35_000)
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--obs", default="paper")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--trainer", choices=("batched", "sb3"), default="batched")
    ap.add_argument("--also-sb3", action="store_true", help="also time xdrone reproduce with the SB3 trainer")
    ap.add_argument("--bracket", action="store_true",
                    help="time xdrone reproduce again after plain SB3 and report the ratio to the mean of both runs "
                         "(a shared machine's load drifts over the minutes plain SB3 takes)")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    agents = 2 * len(seeds)
    print(f"protocol: 2 tasks x {len(seeds)} agents x {args.steps} steps ({args.obs} observation)", flush=True)
    t_ours, how = ours(seeds, args.steps, args.obs, args.jobs, args.trainer)
    print(f"{how}: {t_ours:7.1f} s  ({agents * args.steps / t_ours:,.0f} steps/s, incl. evaluation and figures)",
          flush=True)
    if args.also_sb3 and args.trainer != "sb3":
        t_sb3, how_sb3 = ours(seeds, args.steps, args.obs, args.jobs, "sb3")
        print(f"{how_sb3}: {t_sb3:7.1f} s  ({t_sb3 / t_ours:.2f}x the batched run)", flush=True)
    t_train = None
    if args.trainer == "batched":
        t_train = batched_training(seeds, args.steps, args.obs, args.jobs)
        print(f"batched trainer, training only, {args.jobs} processes: {t_train:7.1f} s  "
              f"({agents * args.steps / t_train:,.0f} steps/s, with the probes and estimators.npz train_agent records)",
              flush=True)
    t_plain = plain(seeds, args.steps, args.obs)
    print(f"plain SB3, one process: {t_plain:7.1f} s  ({agents * args.steps / t_plain:,.0f} steps/s, training only)")
    target = "xdrone reproduce <= 60 s and at least 8x" if args.trainer == "batched" else "at least 2.5x"
    print(f"speed-up: {t_plain / t_ours:.2f}x   (targets: {target})", flush=True)
    if args.bracket:
        t_again, _ = ours(seeds, args.steps, args.obs, args.jobs, args.trainer)
        mean = (t_ours + t_again) / 2
        print(f"{how}, again after plain SB3: {t_again:7.1f} s")
        print(f"speed-up against the mean of both runs ({mean:.1f} s): {t_plain / mean:.2f}x "
              f"(range {t_plain / max(t_ours, t_again):.2f}x-{t_plain / min(t_ours, t_again):.2f}x)")
    if t_train is not None:
        print(f"training alone: {t_plain / t_train:.2f}x")


if __name__ == "__main__":
    main()
