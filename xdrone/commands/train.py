"""`xdrone train`: one DQN agent on a grid task, with the paper's settings."""

from __future__ import annotations

import argparse
from pathlib import Path

from protocol.errors import XdroneError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone train`."""
    p.add_argument("--task", default="episodic", help="episodic or non-episodic (default episodic)")
    p.add_argument("--obs", default="paper", help="observation mode: paper or history (default paper)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=None, help="time steps (default: the paper's 35 000)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/train/<task>-<obs>-seed<N>)")
    p.add_argument("--eval-episodes", type=int, default=200)


def run(args: argparse.Namespace) -> int:
    """Train, save, evaluate and print where everything is."""
    from protocol.state import check_mode
    from protocol.tasks import check_task

    try:
        check_task(args.task)
        check_mode(args.obs)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    if args.steps is not None and args.steps < 100:
        raise XdroneError(f"--steps must be at least 100, got {args.steps}")
    if args.eval_episodes < 1:
        raise XdroneError("--eval-episodes must be at least 1")
    out = args.out or Path("runs/train") / f"{args.task}-{args.obs}-seed{args.seed}"
    from learner.reproduce import Job, run_all

    results = run_all([Job(args.task, args.obs, args.seed, out, args.steps)], n_jobs=1,
                      eval_episodes=args.eval_episodes)
    ev = results[0]["eval"]
    print(f"success rate {ev['success_rate'] * 100:.1f} % over {ev['episodes']} episodes; "
          f"steps / optimal path {ev['mean_ratio'] if ev['mean_ratio'] is not None else float('nan'):.2f}")
    print(f"model: {out / 'model.zip'}")
    print(f"output: {out}")
    return 0
