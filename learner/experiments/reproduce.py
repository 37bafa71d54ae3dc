"""The paper's experiment: both tasks x N agents, probe logs, probabilities, evaluation, results."""

from __future__ import annotations

import csv
import json
import multiprocessing as mp
from pathlib import Path

import numpy as np

from introspection.normalize import normalize_history
from introspection.sentences import explain_choice, explain_why_not
from introspection.transform import success_probability
from learner.dqn.jobs import Job, init_progress_worker, one_blas_thread, report_progress, worker_pool
from learner.dqn.probes import QLOG_HEADER
from learner.task.rewards import max_reward
from protocol.actions import ACTIONS, P_COLUMNS
from protocol.tasks import TASKS

# Probes shown per task, as in the paper's three figures.
FIGURES = (("episodic", "bottom_right"), ("non-episodic", "top_left"), ("non-episodic", "bottom_right"))
TASK_PROBES = {"episodic": ("bottom_right",), "non-episodic": ("top_left", "bottom_right")}

PAPER_REPORTS = {
    "episodic": {"bottom_right": {"left": 0.97, "forward": 0.97, "right": 0.88, "backward": 0.88}},
    "non-episodic": {"bottom_right": {"forward": 0.97, "left": 0.95},
                     "top_left": {"right": 0.95, "forward": 0.86}},
}
"""What the paper states in its text (figures are not numbered beyond these)."""


def run_job(job: Job, eval_episodes: int = 200, finds: bool = False) -> dict:
    """Train, log, evaluate one agent (runs in a worker process)."""
    # Imported here: the parent process only schedules and never needs torch.
    from learner.dqn.train import train_agent

    res = train_agent(job.task, job.obs_mode, job.seed, job.out, job.settings, job.steps, progress=report_progress,
                      reward=job.reward, tensorboard=job.tensorboard)
    return finish_job(job, res.model_path, res.rows, eval_episodes, finds)


def finish_job(job, model_path: Path, rows: list, eval_episodes: int = 200, finds: bool = False) -> dict:
    """After training (either trainer): evaluation, problog.csv, the fidelity audit; the agent's result dict.

    `finds`: also the non-episodic agent's finds per 1000 steps (learner.experiments.finds, 20 mailbox seeds);
    they are measured anyway when the job has a TensorBoard run."""
    from stable_baselines3 import DQN

    from learner.experiments.evaluate import evaluate

    model = DQN.load(model_path, device="cpu")
    ev = evaluate(model, job.task, job.obs_mode, episodes=eval_episodes)
    probs = probe_probabilities(rows, getattr(job, "reward", None) or job.task)
    write_problog(job.out / "problog.csv", rows, probs)
    out = {"task": job.task, "obs_mode": job.obs_mode, "seed": job.seed, "out": str(job.out),
           "eval": ev.as_dict(), "final": {p: dict(zip(ACTIONS, map(float, v[-1][1]))) for p, v in probs.items() if v},
           "fidelity": audit(model, job)}
    board = getattr(job, "tensorboard", None)
    if job.task == "non-episodic" and (finds or board is not None):
        from learner.experiments.finds import finds_per_1000, summarise as finds_summary

        out["finds"] = finds_summary(finds_per_1000(model, job.obs_mode))
    if board is not None:
        from learner.dqn.tensorboard_log import write_results

        write_results(Path(board), int(model.num_timesteps), probs, out["eval"], out.get("finds"))
    return out


FIDELITY_STATES = 100
"""States per set (on- and off-policy) of the fidelity audit of each reproduced agent."""
FIDELITY_KEYS = ("brier", "brier_skill", "ece", "auroc", "ordering_agreement")


def audit(model, job: Job) -> dict:
    """How true each estimator is for this agent (a short `xdrone fidelity`, written beside the model)."""
    from learner.estimates.fidelity import FidelitySettings, run_fidelity

    doc = run_fidelity(model, job.out, job.task, job.obs_mode, FidelitySettings(FIDELITY_STATES, job.seed),
                       job.out / "fidelity", figures=False)
    return {"base_rate": doc["base_rate"], "base_rate_brier": doc["base_rate_brier"],
            "methods": {m: {k: e.get(k) for k in FIDELITY_KEYS} for m, e in doc["methods"].items() if e["available"]}}


def fidelity_summary(results: list[dict]) -> dict:
    """Per mode and task, the mean over agents of each estimator's scores and of the base rate's Brier."""
    out: dict = {}
    for r in results:
        f = r.get("fidelity")
        if not f:
            continue
        cell = out.setdefault(r["obs_mode"], {}).setdefault(r["task"], {"agents": 0, "base_rate_brier": [], "methods": {}})
        cell["agents"] += 1
        cell["base_rate_brier"].append(f["base_rate_brier"])
        for m, scores in f["methods"].items():
            for k, v in scores.items():
                cell["methods"].setdefault(m, {}).setdefault(k, []).append(v)
    for per_task in out.values():
        for cell in per_task.values():
            cell["base_rate_brier"] = float(np.mean(cell["base_rate_brier"]))
            for m, scores in cell["methods"].items():
                cell["methods"][m] = {k: (None if any(v is None for v in vs) else float(np.mean(vs)))
                                      for k, vs in scores.items()}
    return out


def probe_probabilities(rows: list, task: str) -> dict[str, list[tuple[int, np.ndarray]]]:
    """Per probe: (step, P per action) for every logged row, normalised over that probe's history.

    `task` is a task or a reward name (R_M is the trained reward's)."""
    r_max = max_reward(task)
    out: dict[str, list[tuple[int, np.ndarray]]] = {}
    for probe in sorted({r[2] for r in rows}):
        sel = [r for r in rows if r[2] == probe]
        q = np.array([r[3:7] for r in sel], dtype=float)
        p = success_probability(normalize_history(q, r_max), r_max)
        out[probe] = [(int(r[0]), row) for r, row in zip(sel, p)]
    return out


def write_problog(path: Path, rows: list, probs: dict) -> None:
    """The probe log with the success probabilities beside the Q-values."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*QLOG_HEADER, *P_COLUMNS])
        idx = {p: 0 for p in probs}
        for r in rows:
            p = probs[r[2]][idx[r[2]]][1]
            idx[r[2]] += 1
            w.writerow([*r, *(f"{v:.6f}" for v in p)])


def plan(out: Path, seeds: list[int], obs_modes: list[str], steps: int | None, tasks=TASKS) -> list[Job]:
    """The jobs of one reproduction."""
    return [Job(t, m, s, out / m / t / f"seed{s}", steps) for m in obs_modes for t in tasks for s in seeds]


def run_all(jobs: list[Job], n_jobs: int = 2, eval_episodes: int = 200, show_progress: bool = True) -> list[dict]:
    """Run the jobs on `n_jobs` worker processes with a progress bar over all their steps."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    total = sum(j.steps or j.settings.total_timesteps for j in jobs)
    ctx = mp.get_context("spawn")
    queue = ctx.Manager().Queue()
    results: list[dict] = []
    columns = (TextColumn("[bold]training"), BarColumn(), MofNCompleteColumn(), TextColumn("steps"),
               TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, disable=not show_progress, transient=False) as bar, one_blas_thread(), \
            worker_pool(n_jobs, ctx, init_progress_worker, (queue,)) as pool:
        task_id = bar.add_task("train", total=total)
        futures = [pool.submit(run_job, j, eval_episodes) for j in jobs]
        pending = set(futures)
        while pending:
            while not queue.empty():
                bar.advance(task_id, queue.get())
            done = [f for f in pending if f.done()]
            for f in done:
                results.append(f.result())
                pending.discard(f)
            if pending:
                try:
                    bar.advance(task_id, queue.get(timeout=0.2))
                except Exception:
                    pass
        bar.update(task_id, completed=total)
    return sorted(results, key=lambda r: (r["obs_mode"], r["task"], r["seed"]))


def summarise(results: list[dict], obs_modes: list[str]) -> dict:
    """The results.json body: per mode, task, probe and action the final mean/std P; per agent the evaluation."""
    summary: dict = {"paper_reports": PAPER_REPORTS, "modes": {}}
    for mode in obs_modes:
        per_task = {}
        for task in TASKS:
            rs = [r for r in results if r["obs_mode"] == mode and r["task"] == task]
            if not rs:
                continue
            probes = {}
            for probe in TASK_PROBES[task]:
                vals = np.array([[r["final"][probe][a] for a in ACTIONS] for r in rs if probe in r["final"]])
                if vals.size:
                    probes[probe] = {a: {"mean": float(vals[:, i].mean()), "std": float(vals[:, i].std())}
                                     for i, a in enumerate(ACTIONS)}
            agents = [{"seed": r["seed"], **r["eval"]} for r in rs]
            rates = [a["success_rate"] for a in agents]
            per_task[task] = {"r_max": max_reward(task), "probes": probes, "agents": agents,
                              "success_rate_mean": float(np.mean(rates)), "success_rate_std": float(np.std(rates))}
        summary["modes"][mode] = per_task
    return summary


def explanation_lines(summary: dict) -> list[str]:
    """The paper-style sentences at the probe states, from the mean final probabilities."""
    lines = []
    for mode, tasks in summary["modes"].items():
        for task, t in tasks.items():
            for probe, acts in t["probes"].items():
                p = np.array([acts[a]["mean"] for a in ACTIONS])
                best, worst = int(p.argmax()), int(p.argmin())
                where = probe.replace("_", "-")
                lines.append(f"[{mode}, {task}, {where}] {explain_choice(p, best)}.")
                if worst != best:
                    lines.append(f"[{mode}, {task}, {where}] Why not {ACTIONS[worst]}? {explain_why_not(p, best, worst)}.")
    return lines


def write_results(out: Path, summary: dict) -> Path:
    """Write results.json."""
    path = out / "results.json"
    path.write_text(json.dumps(summary, indent=2))
    return path
