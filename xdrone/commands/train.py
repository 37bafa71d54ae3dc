"""`xdrone train`: one DQN agent on a grid task, with the paper's settings."""

from __future__ import annotations

import argparse
from pathlib import Path

from protocol.errors import XdroneError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone train`."""
    p.add_argument("--task", default="episodic", help="episodic or non-episodic (default episodic)")
    p.add_argument("--obs", default="paper", help="observation mode: paper or history (default paper)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the agent's network, exploration and the grid's start cells and mailboxes (default 0)")
    p.add_argument("--steps", type=int, default=None, help="time steps (default: the paper's 35 000)")
    p.add_argument("--reward", default=None,
                   help="reward by name from learner.rewards (default: the task's paper reward; "
                        "non-episodic-away = the paper's non-episodic reward with -1 for a step away)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/train/<task>-<obs>-seed<N>)")
    p.add_argument("--eval-episodes", type=int, default=200,
                   help="greedy episodes flown on the grid after training to measure the success rate (default 200)")
    p.add_argument("--force", action="store_true", help="overwrite the model and logs already in --out")


RESULTS = ("model.zip", "qlog.csv", "problog.csv", "train.json")
"""What a training run writes into its folder, and so what --force would overwrite."""


def check_out(out: Path, force: bool) -> None:
    """Refuse a file where a folder is expected, and a folder with results in it unless `force`."""
    for folder in (out, *out.parents):
        if folder.exists() and not folder.is_dir():
            raise XdroneError(f"--out {out}: {folder} is a file; give a folder for the model and its logs")
    present = [name for name in RESULTS if (out / name).exists()]
    if present and not force:
        raise XdroneError(f"--out {out} already holds a training run ({', '.join(present)}); "
                          "use --force to overwrite it or choose another folder")


def run(args: argparse.Namespace) -> int:
    """Train, save, evaluate and print where everything is."""
    from protocol.state import check_mode
    from protocol.tasks import check_task

    from learner.rewards import check_reward

    try:
        check_task(args.task)
        check_mode(args.obs)
        check_reward(args.task, args.reward)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    if args.steps is not None and args.steps < 100:
        raise XdroneError(f"--steps must be at least 100, got {args.steps}")
    if args.eval_episodes < 1:
        raise XdroneError("--eval-episodes must be at least 1")
    out = args.out or Path("runs/train") / f"{args.task}-{args.obs}-seed{args.seed}"
    check_out(out, args.force)
    from learner.reproduce import Job, run_all

    job = Job(args.task, args.obs, args.seed, out, args.steps)
    if args.reward is None:
        results = run_all([job], n_jobs=1, eval_episodes=args.eval_episodes)
    else:
        # Job has no reward field: train in this process, then the same finish as run_all's worker.
        from learner.reproduce import finish_job
        from learner.train import train_agent

        res = train_agent(job.task, job.obs_mode, job.seed, out, job.settings, job.steps, reward=args.reward)
        results = [finish_job(job, res.model_path, res.rows, args.eval_episodes)]
    ev = results[0]["eval"]
    ratio = "n/a (no episode succeeded)" if ev["mean_ratio"] is None else f"{ev['mean_ratio']:.2f}"
    print(f"success rate {ev['success_rate'] * 100:.1f} % over {ev['episodes']} episodes; steps / optimal path {ratio}")
    print(f"model: {out / 'model.zip'}")
    print(f"output: {out}")
    return 0
