"""`xdrone sweep`: run a sweep file's grid (learner.experiments.sweep_config) locally or on Ray; one table and one figure.

Locally the grid's units (`learner.experiments.sweep_ray.units`: with the batched trainer the seeds of one
task, observation mode and setting train as one batch) go to a pool of worker processes; with
`cluster="ray"` each unit is a Ray task. Both run the same worker code, so the same seeds give
the same agents and numbers (tests/test_learner_sweep.py compares the two).

Writes into the output folder: one folder per agent (`<setting>/<obs>/<task>/seed<N>`, as
`xdrone reproduce` writes them), `sweep.csv` (one row per agent), `sweep.md` (per setting, task
and mode the mean and spread over seeds), `sweep.png` and `sweep.json` (everything).
"""

from __future__ import annotations

import csv
import json
import multiprocessing as mp
from concurrent.futures import as_completed
from pathlib import Path

import numpy as np

from learner.experiments.sweep_config import SweepConfig, sweep_jobs

COLUMNS = ("setting", "task", "obs", "seed", "success_rate", "mean_ratio", "finds_per_1000", "finds_min")


def _worker_init() -> None:
    from learner.dqn.jobs import init_progress_worker

    init_progress_worker(None)  # no step-progress queue: the sweep's bar counts agents


def run_local(jobs: list, trainer: str, eval_episodes: int, n_jobs: int, show_progress: bool = True) -> list[dict]:
    """The units of `jobs` on `n_jobs` local worker processes (our pool); result dicts with their outs."""
    from learner.experiments.batched_reproduce import run_chunk
    from learner.dqn.jobs import one_blas_thread, worker_pool
    from learner.experiments.reproduce import run_job
    from learner.experiments.sweep_ray import ProgressBar, units

    parts = units(jobs, trainer)
    results: list[dict] = []
    with ProgressBar(len(jobs), show_progress, "sweep") as advance, one_blas_thread(), \
            worker_pool(max(1, min(n_jobs, len(parts))), mp.get_context("spawn"), _worker_init) as pool:
        futures = {}
        for part in parts:
            chunk = [jobs[i] for i in part]
            if trainer == "batched":
                futures[pool.submit(run_chunk, chunk, eval_episodes, True)] = part
            else:
                for i in part:
                    futures[pool.submit(run_job, jobs[i], eval_episodes, True)] = [i]
        for f in as_completed(futures):
            out = f.result()
            results.extend(out if isinstance(out, list) else [out])
            advance(len(futures[f]))
    return results


def run_sweep(cfg: SweepConfig, out: Path, cluster: str = "local", address: str | None = None, n_jobs: int = 2,
              tensorboard: Path | None = None, show_progress: bool = True) -> dict:
    """Run the whole grid; write the table, figure and sweep.json; return the sweep.json body."""
    out.mkdir(parents=True, exist_ok=True)
    jobs = sweep_jobs(cfg, out, tensorboard)
    if cluster == "ray":
        from learner.experiments.sweep_ray import run_on_ray

        results = run_on_ray(jobs, cfg.trainer, cfg.eval_episodes, address, show_progress, finds=True)
    else:
        results = run_local(jobs, cfg.trainer, cfg.eval_episodes, n_jobs, show_progress)
    setting_of = {str(j.out): (st.name, st.reward) for st in cfg.settings for j in jobs
                  if str(j.out).startswith(str(out / st.name) + "/")}
    for r in results:
        r["setting"], r["reward"] = setting_of[r["out"]]
    order = {st.name: i for i, st in enumerate(cfg.settings)}
    results.sort(key=lambda r: (order[r["setting"]], r["obs_mode"], r["task"], r["seed"]))
    rows = [row_of(r) for r in results]
    summary = summarise(rows)
    doc = {"sweep": {"tasks": cfg.tasks, "obs": cfg.obs, "seeds": cfg.seeds, "steps": cfg.steps or 35_000,
                     "eval_episodes": cfg.eval_episodes, "trainer": cfg.trainer, "cluster": cluster,
                     "settings": {st.name: {"reward": st.reward, **st.settings.as_dict()} for st in cfg.settings}},
           "summary": summary, "agents": results}
    write_table(out, rows, summary)
    doc["figure"] = str(sweep_figure(out / "sweep.png", summary, cfg))
    (out / "sweep.json").write_text(json.dumps(doc, indent=2, default=str))
    return doc


def row_of(r: dict) -> dict:
    """One agent's table row."""
    finds = r.get("finds") or {}
    return {"setting": r["setting"], "task": r["task"], "obs": r["obs_mode"], "seed": r["seed"],
            "success_rate": r["eval"]["success_rate"], "mean_ratio": r["eval"]["mean_ratio"],
            "finds_per_1000": finds.get("mean"), "finds_min": finds.get("min")}


def summarise(rows: list[dict]) -> list[dict]:
    """Per setting, task and mode: mean and std over seeds of the success rate, path ratio and finds."""
    cells: dict[tuple, list[dict]] = {}
    for row in rows:
        cells.setdefault((row["setting"], row["task"], row["obs"]), []).append(row)
    out = []
    for (setting, task, obs), rs in cells.items():
        cell = {"setting": setting, "task": task, "obs": obs, "agents": len(rs)}
        for key in ("success_rate", "mean_ratio", "finds_per_1000", "finds_min"):
            vals = [r[key] for r in rs if r[key] is not None]
            cell[key] = {"mean": float(np.mean(vals)), "std": float(np.std(vals)),
                         "min": float(np.min(vals))} if vals else None
        out.append(cell)
    return out


def _fmt(v: dict | None, pct: bool = False) -> str:
    if v is None:
        return "-"
    if pct:
        return f"{v['mean'] * 100:.1f} ± {v['std'] * 100:.1f} %"
    return f"{v['mean']:.2f} ± {v['std']:.2f}"


def write_table(out: Path, rows: list[dict], summary: list[dict]) -> None:
    """sweep.csv (per agent) and sweep.md (per setting, task and mode over seeds)."""
    with (out / "sweep.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for row in rows:
            w.writerow({k: ("" if row[k] is None else row[k]) for k in COLUMNS})
    lines = ["| setting | task | obs | agents | success (greedy, mean ± std) | steps / optimal | "
             "finds per 1000 | fewest finds (worst seed) |", "|---|---|---|---|---|---|---|---|"]
    for c in summary:
        worst = "-" if c["finds_min"] is None else f"{c['finds_min']['min']:.0f}"
        lines.append(f"| {c['setting']} | {c['task']} | {c['obs']} | {c['agents']} | {_fmt(c['success_rate'], True)} | "
                     f"{_fmt(c['mean_ratio'])} | {_fmt(c['finds_per_1000'])} | {worst} |")
    (out / "sweep.md").write_text("\n".join(lines) + "\n")


def sweep_figure(path: Path, summary: list[dict], cfg: SweepConfig) -> Path:
    """One figure: per task a panel, per mode a bar group, per setting a bar (mean ± std over seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cfg.tasks), figsize=(5.5 * len(cfg.tasks), 4), squeeze=False)
    width = 0.8 / max(len(cfg.settings), 1)
    for ax, task in zip(axes[0], cfg.tasks):
        key, label = (("success_rate", "greedy success rate") if task == "episodic"
                      else ("finds_per_1000", "finds per 1000 steps"))
        for i, st in enumerate(cfg.settings):
            means, stds = [], []
            for mode in cfg.obs:
                cell = next((c for c in summary if (c["setting"], c["task"], c["obs"]) == (st.name, task, mode)), None)
                v = cell[key] if cell else None
                means.append(v["mean"] if v else 0.0)
                stds.append(v["std"] if v else 0.0)
            x = np.arange(len(cfg.obs)) + (i - (len(cfg.settings) - 1) / 2) * width
            ax.bar(x, means, width, yerr=stds, capsize=3, label=st.name)
        ax.set_xticks(np.arange(len(cfg.obs)), [f"{m} observation" for m in cfg.obs])
        ax.set_ylabel(label)
        ax.set_title(f"{task} ({len(cfg.seeds)} seeds, mean ± std)")
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
