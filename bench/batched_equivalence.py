"""Is the batched trainer SB3's DQN? Both trainers on the same seeds, compared with rank tests.

For every observation mode, task and seed the paper's full protocol is run twice: with SB3's own
DQN (`learner.experiments.reproduce.run_all`, i.e. `learner.dqn.train.train_agent`) and with the batched trainer
(`learner.experiments.batched_reproduce.run_all_batched`). Per (mode, task) it compares, over the seeds,
the evaluation success rate and the final success probability at every probe and action:

- Mann-Whitney U, two-sided (unpaired: are the two trainers' outcomes one distribution?),
- Wilcoxon signed-rank, two-sided, paired by seed (the two runs of a seed share the initial
  weights and the random streams, so pairing is more sensitive to a systematic difference),

both from scipy.stats, plus the mean difference with a 95 % t interval. It also reports, per seed,
the first logged probe step at which the two runs part (float rounding grows until an action differs).

Run: .venv/bin/python -m bench.batched_equivalence --out runs/equivalence [--seeds 0-9] [--obs paper,history]
Writes `equivalence.json`, `equivalence.md` and SB3-vs-batched figures under --out; each trainer's runs are kept (and reused
when rerun) under --out/sb3 and --out/batched.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np


def _load_or_run(out: Path, trainer: str, seeds: list[int], modes: list[str], steps: int | None,
                 n_jobs: int, eval_episodes: int) -> dict:
    """One trainer's per-agent results (cached in out/trainer/results.json) and its wall time."""
    from learner.experiments.reproduce import plan

    cache = out / trainer / "agents.json"
    if cache.exists():
        return json.loads(cache.read_text())
    jobs = plan(out / trainer, seeds, modes, steps)
    t0 = time.perf_counter()
    if trainer == "sb3":
        from learner.experiments.reproduce import run_all

        results = run_all(jobs, n_jobs=n_jobs, eval_episodes=eval_episodes, show_progress=False)
    else:
        from learner.experiments.batched_reproduce import run_all_batched

        results = run_all_batched(jobs, n_jobs=n_jobs, eval_episodes=eval_episodes, show_progress=False)
    data = {"trainer": trainer, "wall_time_s": round(time.perf_counter() - t0, 1), "agents": results}
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(data, indent=2))
    return data


def _divergence(a: Path, b: Path, tol: float = 1e-3) -> int | None:
    """First probe step where the two logs part: other (step, episode) or a Q-value off by > tol.

    While two runs take the same actions their Q-values differ by float drift only (below 1e-4
    in these runs); once an action differs they move apart by 1e-2 and more within a few probes.
    The episode column alone would miss that: most `paper` episodes end at the 150-step limit
    whatever the actions, and the non-episodic task has no episodes. None: they never part.
    """
    with a.open() as fa, b.open() as fb:
        ra, rb = list(csv.reader(fa))[1:], list(csv.reader(fb))[1:]
    for x, y in zip(ra, rb):
        if x[:3] != y[:3] or np.abs(np.array(x[3:], float) - np.array(y[3:], float)).max() > tol:
            return int(min(int(x[0]), int(y[0])))
    return None if len(ra) == len(rb) else int((ra if len(ra) < len(rb) else rb)[-1][0])


def compare(x: list[float], y: list[float]) -> dict:
    """Rank tests and the mean difference of two equally long, seed-paired samples."""
    from scipy import stats

    xa, ya = np.asarray(x, float), np.asarray(y, float)
    d = ya - xa
    out = {"sb3_mean": float(xa.mean()), "sb3_std": float(xa.std()), "batched_mean": float(ya.mean()),
           "batched_std": float(ya.std()), "mean_diff": float(d.mean())}
    out["mannwhitney_u"], out["mannwhitney_p"] = (float(v) for v in stats.mannwhitneyu(ya, xa, alternative="two-sided"))
    if np.all(d == 0):
        out["wilcoxon_w"], out["wilcoxon_p"] = 0.0, 1.0
    else:
        w = stats.wilcoxon(ya, xa, alternative="two-sided")
        out["wilcoxon_w"], out["wilcoxon_p"] = float(w.statistic), float(w.pvalue)
    if d.std() > 0:
        lo, hi = stats.ttest_rel(ya, xa).confidence_interval(0.95)
        out["diff_ci95"] = [float(lo), float(hi)]
    else:
        out["diff_ci95"] = [float(d.mean()), float(d.mean())]
    return out


def analyse(sb3: dict, batched: dict) -> dict:
    """Per mode and task: per-seed values and the tests for success rate and every final P."""
    from learner.experiments.reproduce import TASK_PROBES
    from protocol.actions import ACTIONS

    def index(data):
        return {(r["obs_mode"], r["task"], r["seed"]): r for r in data["agents"]}

    a, b = index(sb3), index(batched)
    report: dict = {"wall_time_s": {"sb3": sb3["wall_time_s"], "batched": batched["wall_time_s"]}, "groups": []}
    for mode, task in sorted({(k[0], k[1]) for k in a}):
        seeds = sorted(k[2] for k in a if k[:2] == (mode, task) and k in b)
        ra, rb = [a[(mode, task, s)] for s in seeds], [b[(mode, task, s)] for s in seeds]
        group = {"obs_mode": mode, "task": task, "seeds": seeds, "metrics": []}
        metrics = [("success rate", [r["eval"]["success_rate"] for r in ra], [r["eval"]["success_rate"] for r in rb])]
        for probe in TASK_PROBES[task]:
            for act in ACTIONS:
                metrics.append((f"P {probe} {act}", [r["final"][probe][act] for r in ra], [r["final"][probe][act] for r in rb]))
        for name, x, y in metrics:
            group["metrics"].append({"metric": name, "sb3": x, "batched": y, **compare(x, y)})
        group["divergence_step"] = [_divergence(Path(x["out"]) / "qlog.csv", Path(y["out"]) / "qlog.csv")
                                    for x, y in zip(ra, rb)]
        report["groups"].append(group)
    return report


def markdown(report: dict) -> str:
    """The tables of docs/batched-trainer.md."""
    lines = []
    n_tests = sum(len(g["metrics"]) for g in report["groups"])
    for g in report["groups"]:
        lines.append(f"#### {g['task']}, `{g['obs_mode']}` observation (seeds {g['seeds'][0]}-{g['seeds'][-1]})\n")
        lines.append("| metric | SB3 mean ± std | batched mean ± std | diff [95 % CI] | MWU U, p | Wilcoxon W, p |")
        lines.append("|---|---|---|---|---|---|")
        for m in g["metrics"]:
            pct = 100.0
            lo, hi = m["diff_ci95"]
            lines.append(f"| {m['metric']} | {m['sb3_mean'] * pct:.1f} ± {m['sb3_std'] * pct:.1f} % "
                         f"| {m['batched_mean'] * pct:.1f} ± {m['batched_std'] * pct:.1f} % "
                         f"| {m['mean_diff'] * pct:+.1f} [{lo * pct:+.1f}, {hi * pct:+.1f}] "
                         f"| {m['mannwhitney_u']:.0f}, {m['mannwhitney_p']:.2f} | {m['wilcoxon_w']:.0f}, {m['wilcoxon_p']:.2f} |")
        sr = next(m for m in g["metrics"] if m["metric"] == "success rate")
        lines.append("")
        lines.append("Per-seed success rate, SB3 / batched: " + ", ".join(
            f"{s}: {x * 100:.1f} / {y * 100:.1f}" for s, x, y in zip(g["seeds"], sr["sb3"], sr["batched"])) + " %.")
        div = ["never" if d is None else str(d) for d in g["divergence_step"]]
        lines.append("First probe step where the two runs part (another episode end, or a Q-value off by more than 1e-3), per seed: " + ", ".join(div) + ".\n")
    ps = [m["mannwhitney_p"] for g in report["groups"] for m in g["metrics"]]
    pw = [m["wilcoxon_p"] for g in report["groups"] for m in g["metrics"]]
    lines.append(f"{n_tests} comparisons; smallest p: Mann-Whitney {min(ps):.3f}, Wilcoxon {min(pw):.3f} "
                 f"(Bonferroni level for 5 %: {0.05 / n_tests:.4f}); p < 0.05 in {sum(p < 0.05 for p in ps)} "
                 f"(MWU) and {sum(p < 0.05 for p in pw)} (Wilcoxon) of {n_tests}, about {0.05 * n_tests:.1f} "
                 "expected by chance if the trainers are the same.")
    w = report["wall_time_s"]
    lines.append(f"\nWall time, training + evaluation of all agents, 2 worker processes each: SB3 {w['sb3']} s, "
                 f"batched {w['batched']} s.")
    return "\n".join(lines) + "\n"


def overlay_figures(report: dict, sb3: dict, batched: dict, folder: Path, points: int = 200) -> list[Path]:
    """Per mode, task and shown probe: mean P per action over training, SB3 solid, batched dashed."""
    from learner.experiments.figures import plt, read_problog
    from protocol.actions import COLOURS
    from learner.experiments.reproduce import FIGURES
    from protocol.actions import ACTIONS

    paths = []
    for g in report["groups"]:
        for task, probe in FIGURES:
            if task != g["task"]:
                continue
            fig, ax = plt.subplots(figsize=(8, 4.2), dpi=110)
            for data, style, name in ((sb3, "-", "SB3"), (batched, "--", "batched")):
                logs = [Path(r["out"]) / "problog.csv" for r in data["agents"]
                        if r["obs_mode"] == g["obs_mode"] and r["task"] == task]
                curves = [c for c in (read_problog(p, probe) for p in logs) if len(c[0]) >= 2]
                grid = np.linspace(max(c[0][0] for c in curves), min(c[0][-1] for c in curves), points)
                for i, a in enumerate(ACTIONS):
                    m = np.stack([np.interp(grid, s, p[:, i]) for s, p in curves]).mean(axis=0)
                    ax.plot(grid, m * 100, style, color=COLOURS[a], label=f"{a}, {name} (final {m[-1] * 100:.0f} %)")
            ax.set_xlabel("time step")
            ax.set_ylabel("success probability (%)")
            ax.set_ylim(0, 102)
            ax.set_title(f"{task}, {probe.replace('_', '-')} ({g['obs_mode']} obs): mean over {len(g['seeds'])} seeds")
            ax.grid(alpha=0.3)
            ax.legend(loc="lower right", fontsize=7, ncol=2)
            fig.tight_layout()
            path = folder / f"{g['obs_mode']}-{task}-{probe}.png"
            path.parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(path)
            plt.close(fig)
            paths.append(path)
    return paths


def _seeds(text: str) -> list[int]:
    if "-" in text and "," not in text:
        lo, hi = (int(v) for v in text.split("-"))
        return list(range(lo, hi + 1))
    return [int(v) for v in text.split(",")]


def main() -> None:
    """Run (or reuse) both trainers' agents, compare them, write equivalence.json and .md."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/equivalence"))
    ap.add_argument("--seeds", type=_seeds, default=list(range(10)))
    ap.add_argument("--obs", default="paper,history")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--eval-episodes", type=int, default=200)
    ap.add_argument("--figures", type=Path, default=None, help="folder for the SB3-vs-batched figures (default OUT/figures)")
    args = ap.parse_args()
    modes = [m for m in args.obs.split(",") if m]
    args.out.mkdir(parents=True, exist_ok=True)
    batched = _load_or_run(args.out, "batched", args.seeds, modes, args.steps, args.jobs, args.eval_episodes)
    print(f"batched: {batched['wall_time_s']} s", flush=True)
    sb3 = _load_or_run(args.out, "sb3", args.seeds, modes, args.steps, args.jobs, args.eval_episodes)
    print(f"sb3: {sb3['wall_time_s']} s", flush=True)
    report = analyse(sb3, batched)
    (args.out / "equivalence.json").write_text(json.dumps(report, indent=2))
    md = markdown(report)
    (args.out / "equivalence.md").write_text(md)
    print(md)
    for path in overlay_figures(report, sb3, batched, args.figures or args.out / "figures"):
        print(f"figure: {path}")


if __name__ == "__main__":
    main()
