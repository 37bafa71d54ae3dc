"""`xdrone reproduce`: the paper's experiment, both tasks x 5 agents, with logs, results and figures."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from protocol.errors import XdroneError


def _int_list(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected integers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("expected at least one seed")
    return values


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone reproduce`."""
    p.add_argument("--steps", type=int, default=None, help="time steps per agent (default: the paper's 35 000)")
    p.add_argument("--seeds", type=_int_list, default=[0, 1, 2, 3, 4], help="agent seeds, e.g. '0,1,2,3,4' (default 5 agents)")
    p.add_argument("--obs", default="paper", help="observation mode(s): paper, history, history2, belief or a list such as 'paper,history' (default paper)")
    p.add_argument("--jobs", type=int, default=2, help="agents trained at once (default 2, one per core)")
    p.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="output folder (default runs/reproduce)")
    p.add_argument("--eval-episodes", type=int, default=200,
                   help="greedy episodes flown on the grid by each trained agent to measure its success rate (default 200)")
    p.add_argument("--tasks", default="episodic,non-episodic", help=argparse.SUPPRESS)
    p.add_argument("--tensorboard", type=Path, default=None, metavar="DIR",
                   help="write every agent's training curves to DIR/<task>-<obs>-seed<N> (tensorboard --logdir DIR)")
    p.add_argument("--cluster", choices=("local", "ray"), default="local",
                   help="local: worker processes on this machine (default); ray: one Ray task per task and "
                        "observation mode (ray.init() here, or the cluster at --address / RAY_ADDRESS)")
    p.add_argument("--address", default=None, help="the Ray cluster to join (with --cluster ray; default RAY_ADDRESS "
                                                   "or a Ray started on this machine)")
    p.add_argument("--trainer", choices=("batched", "sb3"), default="batched",
                   help="batched: a task's agents trained together in stacked networks with SB3's DQN semantics "
                        "(default: ten agents, where its speed matters; docs/batched-trainer.md); sb3: "
                        "Stable-Baselines3's own DQN, one agent at a time (xdrone train's default, which remakes the "
                        "shipped episodic models byte for byte)")


def run(args: argparse.Namespace) -> int:
    """Train all agents, write logs, results.json and figures, print the explanations."""
    from protocol.state import check_mode
    from protocol.tasks import check_task

    modes = [m.strip() for m in args.obs.split(",") if m.strip()]
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    try:
        for m in modes or [""]:
            check_mode(m)
        for t in tasks:
            check_task(t)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    if args.steps is not None and args.steps < 100:
        raise XdroneError(f"--steps must be at least 100, got {args.steps}")
    if args.jobs < 1:
        raise XdroneError(f"--jobs must be at least 1, got {args.jobs}")
    if args.eval_episodes < 1:
        raise XdroneError(f"--eval-episodes must be at least 1, got {args.eval_episodes}")
    from xdrone.folder_options import check_folder

    check_folder(args.out, "--out", "the results")
    if args.tensorboard is not None:
        from xdrone.folder_options import check_tensorboard

        check_tensorboard(args.tensorboard)
    if args.address is not None and args.cluster != "ray":
        raise XdroneError("--address needs --cluster ray")
    if args.cluster == "ray":
        from learner.experiments.sweep_ray import check_ray

        try:
            check_ray()
        except ValueError as exc:
            raise XdroneError(str(exc)) from None
    reproduce(args.out, args.seeds, modes, args.steps, args.jobs, args.eval_episodes, tasks, trainer=args.trainer,
              tensorboard=args.tensorboard, cluster=args.cluster, address=args.address)
    return 0


def _import_figures() -> None:
    import introspection.fidelity_figures  # noqa: F401
    import learner.experiments.figures  # noqa: F401


def reproduce(out: Path, seeds: list[int], modes: list[str], steps: int | None, jobs: int,
              eval_episodes: int = 200, tasks: list[str] | None = None, quiet: bool = False,
              trainer: str = "batched", tensorboard: Path | None = None, cluster: str = "local",
              address: str | None = None) -> dict:
    """Run the whole protocol and write its artefacts under `out`; return the summary."""
    import threading

    from learner.experiments.reproduce import FIGURES, explanation_lines, plan, run_all, summarise, write_results
    from protocol.tasks import TASKS

    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    job_list = plan(out, seeds, modes, steps, tuple(tasks or TASKS))
    if tensorboard is not None:
        from dataclasses import replace

        from learner.dqn.tensorboard_log import run_name

        job_list = [replace(j, tensorboard=tensorboard / run_name(j.task, j.obs_mode, j.seed)) for j in job_list]
    # The figures' imports (matplotlib, about 0.7 s) while the workers train, not after them.
    preload = threading.Thread(target=_import_figures, daemon=True)
    preload.start()
    if cluster == "ray":
        from learner.experiments.sweep_ray import run_on_ray

        results = run_on_ray(job_list, trainer, eval_episodes, address, show_progress=not quiet)
    else:
        if trainer == "batched":
            from learner.experiments.batched_reproduce import run_all_batched as run_all
        results = run_all(job_list, n_jobs=jobs, eval_episodes=eval_episodes, show_progress=not quiet)
    summary = summarise(results, modes)
    preload.join()
    from learner.experiments.figures import probability_figure
    summary["protocol"] = {"seeds": seeds, "steps": steps or 35_000, "obs_modes": modes, "jobs": jobs,
                           "eval_episodes": eval_episodes, "trainer": trainer, "cluster": cluster, "wall_time_s": None}
    figures = []
    for mode in modes:
        for task, probe in FIGURES:
            logs = [j.out / "problog.csv" for j in job_list if j.obs_mode == mode and j.task == task]
            if logs:
                title = f"{task}, {probe.replace('_', '-')} ({mode} observation)"
                figures.append(probability_figure(logs, probe, title, out / "figures" / f"{mode}-{task}-{probe}.png"))
    from introspection.fidelity_figures import brier_figure
    from learner.experiments.reproduce import fidelity_summary

    summary["fidelity"] = fidelity_summary(results)
    for mode, per_task in summary["fidelity"].items():
        figures.append(brier_figure(out / "figures" / f"{mode}-fidelity.png", per_task,
                                    f"How true each estimator is ({mode} observation, mean over agents)"))
    summary["protocol"]["wall_time_s"] = round(time.perf_counter() - t0, 1)
    summary["figures"] = [str(f) for f in figures]
    path = write_results(out, summary)
    if not quiet:
        for line in explanation_lines(summary):
            print(line)
        for mode, per_task in summary["modes"].items():
            for task, t in per_task.items():
                print(f"[{mode}, {task}] evaluation success rate {t['success_rate_mean'] * 100:.1f} % "
                      f"± {t['success_rate_std'] * 100:.1f} over {len(t['agents'])} agents")
        for mode, per_task in summary["fidelity"].items():
            for task, cell in per_task.items():
                scores = "  ".join(f"{m} {v['brier']:.3f}/{v['ece']:.3f}" for m, v in cell["methods"].items())
                print(f"[{mode}, {task}] fidelity Brier/ECE (base rate Brier {cell['base_rate_brier']:.3f}): {scores}")
        print(f"results: {path}")
        print(f"output: {out}  ({summary['protocol']['wall_time_s']} s)")
    return summary
