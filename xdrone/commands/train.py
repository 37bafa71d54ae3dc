"""`xdrone train`: one DQN agent on a grid task, with the paper's settings."""

from __future__ import annotations

import argparse
from pathlib import Path

from protocol.errors import XdroneError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone train`."""
    p.add_argument("--task", default="episodic", help="episodic or non-episodic (default episodic)")
    p.add_argument("--obs", default="paper", help="observation mode: paper, history, history2 or belief (default paper)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the agent's network, exploration and the grid's start cells and mailboxes (default 0)")
    p.add_argument("--steps", type=int, default=None, help="time steps (default: the paper's 35 000)")
    p.add_argument("--reward", default=None,
                   help="reward by name from learner.task.rewards (default: the task's paper reward; "
                        "non-episodic-away = the paper's non-episodic reward with -1 for a step away)")
    p.add_argument("--lr", type=float, default=None, help="learning rate (default: the paper's 0.001)")
    p.add_argument("--dqn", action="append", default=[], metavar="KEY=VALUE",
                   help="a DQN setting, repeatable: exploration_fraction, exploration_initial_eps, "
                        "exploration_final_eps, gamma, tau, target_update_interval, batch_size, buffer_size, "
                        "train_freq, gradient_steps, max_grad_norm, learning_starts (absolute), "
                        "net_arch (e.g. 128,128) (default: the paper's, SB3's defaults)")
    p.add_argument("--tensorboard", type=Path, default=None, metavar="DIR",
                   help="write training curves (SB3's scalars, probe probabilities, evaluation) to DIR/<task>-<obs>-seed<N>")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/train/<task>-<obs>-seed<N>)")
    p.add_argument("--eval-episodes", type=int, default=200,
                   help="greedy episodes flown on the grid after training to measure the success rate (default 200)")
    p.add_argument("--force", action="store_true", help="overwrite the model and logs already in --out")
    p.add_argument("--trainer", choices=("sb3", "batched"), default="sb3",
                   help="sb3 = Stable-Baselines3's own DQN (default: the shipped episodic models' commands omit it "
                        "and remake them byte for byte with it); batched = the batched trainer (the same DQN "
                        "semantics, several times faster, not bit-identical; docs/batched-trainer.md). xdrone "
                        "reproduce defaults to batched because it trains ten agents, where the speed matters more")
    p.add_argument("--range-noise", default=None, metavar="M or LOW:HIGH",
                   help="range-sensor noise of the training grid, metres (1 sigma), or a range drawn from per "
                        "episode (domain randomization), e.g. 0:1.5; the belief then weighs readings by their "
                        "likelihood (default: an exact sensor)")
    p.add_argument("--move-failure", default=None, metavar="P or LOW:HIGH",
                   help="share of moves that fail (the drone stays), or a range drawn from per episode, e.g. 0:0.1 "
                        "(default: none)")


RESULTS = ("model.zip", "qlog.csv", "problog.csv", "train.json")
"""What a training run writes into its folder, and so what --force would overwrite."""


def check_out(out: Path, force: bool) -> None:
    """Refuse a file where a folder is expected, and a folder with results in it unless `force`."""
    from xdrone.folder_options import check_folder

    check_folder(out, "--out", "the model and its logs")
    present = [name for name in RESULTS if (out / name).exists()]
    if present and not force:
        raise XdroneError(f"--out {out} already holds a training run ({', '.join(present)}); "
                          "use --force to overwrite it or choose another folder")


def dqn_settings(lr: float | None, pairs: list[str]):
    """The paper's settings with `--lr` and the `--dqn KEY=VALUE` pairs applied; XdroneError naming a bad one."""
    from learner.dqn.options import parse_pairs, settings_from

    try:
        values = parse_pairs(pairs)
        if lr is not None:
            if not lr > 0 or lr == float("inf"):
                raise ValueError(f"--lr must be a number > 0, got {lr}")
            if "learning_rate" in values and values["learning_rate"] != lr:
                raise ValueError("--lr and --dqn learning_rate disagree; give one")
            values["learning_rate"] = lr
        return settings_from(values)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None


def training_command(args: argparse.Namespace, settings) -> str:
    """The `xdrone train` command line that remakes this run (seed, steps, reward and settings explicit)."""
    import shlex

    from learner.dqn.options import noise_args, option_args

    argv = ["xdrone", "train", "--task", args.task, "--obs", args.obs, "--seed", str(args.seed)]
    if args.steps is not None:
        argv += ["--steps", str(args.steps)]
    if args.reward is not None:
        argv += ["--reward", args.reward]
    if args.trainer != "sb3":
        argv += ["--trainer", args.trainer]
    return shlex.join(argv + noise_args(getattr(args, "noise", None)) + option_args(settings))


def record_command(meta_path: Path, args: argparse.Namespace, settings) -> None:
    """Add the training command to train.json, so the model says how to remake it."""
    import json

    meta = json.loads(meta_path.read_text())
    meta["command"] = training_command(args, settings)
    meta_path.write_text(json.dumps(meta, indent=2))


def train_in_process(job, eval_episodes: int) -> dict:
    """One SB3 agent in a noisy world, trained here (the reproduction's worker trains exact worlds only)."""
    from learner.dqn.train import train_agent
    from learner.experiments.reproduce import finish_job

    res = train_agent(job.task, job.obs_mode, job.seed, job.out, job.settings, job.steps, reward=job.reward,
                      tensorboard=job.tensorboard, noise=job.noise)
    return finish_job(job, res.model_path, res.rows, eval_episodes)


def run(args: argparse.Namespace) -> int:
    """Train, save, evaluate and print where everything is."""
    from protocol.state import check_mode
    from protocol.tasks import check_task

    from learner.task.rewards import check_reward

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
    settings = dqn_settings(args.lr, args.dqn)
    from learner.dqn.options import noise_from

    try:
        args.noise = noise_from(args.range_noise, args.move_failure)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    out = args.out or Path("runs/train") / f"{args.task}-{args.obs}-seed{args.seed}"
    check_out(out, args.force)
    from learner.experiments.reproduce import Job, run_all

    board = None
    if args.tensorboard is not None:
        from learner.dqn.tensorboard_log import run_name
        from xdrone.folder_options import check_tensorboard

        check_tensorboard(args.tensorboard)
        board = args.tensorboard / run_name(args.task, args.obs, args.seed)
    job = Job(args.task, args.obs, args.seed, out, args.steps, settings, args.reward, board, args.noise)
    if args.trainer == "batched":
        from learner.experiments.batched_reproduce import run_all_batched

        results = run_all_batched([job], n_jobs=1, eval_episodes=args.eval_episodes)
    elif args.noise is not None:
        results = [train_in_process(job, args.eval_episodes)]
    else:
        results = run_all([job], n_jobs=1, eval_episodes=args.eval_episodes)
    record_command(out / "train.json", args, settings)
    ev = results[0]["eval"]
    ratio = "n/a (no episode succeeded)" if ev["mean_ratio"] is None else f"{ev['mean_ratio']:.2f}"
    print(f"success rate {ev['success_rate'] * 100:.1f} % over {ev['episodes']} episodes; steps / optimal path {ratio}")
    print(f"model: {out / 'model.zip'}")
    print(f"output: {out}")
    return 0
