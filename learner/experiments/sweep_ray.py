"""Agents trained as Ray tasks: `xdrone reproduce --cluster ray` and `xdrone sweep --cluster ray`.

The jobs are cut into units (`units`): with the batched trainer one unit per task, observation
mode, reward and DQN setting (its seeds train as one batch), with SB3's trainer one per agent.
Each unit is one Ray task (one CPU) that runs exactly what a local worker process runs
(`learner.experiments.batched_reproduce.run_chunk` or `learner.experiments.reproduce.run_job`) in a scratch folder of
the node it lands on, and returns the result dicts and every file written (model, logs, audit,
TensorBoard events), which the driver writes where the local run would have. So a cluster's
nodes need the project installed (`pip install -e .[ray]`), not a shared disk, and an agent's
results are the local run's: they depend on its own job only, not on the batch or the machine
(on a machine with another processor, float32 results may differ in the last bits).

`ray.init()` starts Ray on this machine (all its cores) unless an address is given (or
RAY_ADDRESS is set); an already initialised Ray (a test's) is used as it is.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

MISSING = "Ray is not installed; pip install -e .[ray]"
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1"}
"""Ray worker processes, like our local workers, run one BLAS thread each (see learner.dqn.jobs.one_blas_thread)."""


def check_ray() -> None:
    """ValueError with the install line when Ray is missing."""
    try:
        import ray  # noqa: F401
    except ImportError:
        raise ValueError(MISSING) from None


def units(jobs: Sequence, trainer: str) -> list[list[int]]:
    """Indices of the jobs of each Ray task, in first-seen order."""
    if trainer != "batched":
        return [[i] for i in range(len(jobs))]
    groups: dict[tuple, list[int]] = {}
    for i, j in enumerate(jobs):
        key = (j.task, j.obs_mode, j.steps, getattr(j, "reward", None),
               json.dumps(j.settings.as_dict(), sort_keys=True, default=repr))
        groups.setdefault(key, []).append(i)
    return list(groups.values())


def run_unit(jobs: list, trainer: str, eval_episodes: int, finds: bool = False) -> tuple[list[dict], list[dict]]:
    """Train and finish `jobs` in a scratch folder; (result dicts, per job {"out"|"tb": {relative path: bytes}})."""
    from learner.experiments.batched_reproduce import run_chunk
    from learner.experiments.reproduce import run_job

    with tempfile.TemporaryDirectory(prefix="xdrone-ray-") as tmp:
        scratch = [replace(j, out=Path(tmp) / f"agent{i}",
                           tensorboard=None if j.tensorboard is None else Path(tmp) / f"board{i}")
                   for i, j in enumerate(jobs)]
        if trainer == "batched":
            results = run_chunk(scratch, eval_episodes, finds)
        else:
            results = [run_job(j, eval_episodes, finds) for j in scratch]
        files = [{"out": _read_tree(j.out), "tb": _read_tree(j.tensorboard) if j.tensorboard else {}} for j in scratch]
    return results, files


def _read_tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(Path(root).rglob("*")) if p.is_file()}


def _write_tree(root: Path, files: dict[str, bytes]) -> None:
    for rel, data in files.items():
        path = Path(root) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def init_ray(address: str | None) -> bool:
    """Connect to (or start) Ray with the project's worker environment; True if this call started it (and so should
    shut it down). `address` (or RAY_ADDRESS) joins a cluster; none starts one on this machine's cores."""
    import ray

    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS") or None
    kwargs: dict = {"runtime_env": {"env_vars": WORKER_ENV}, "log_to_driver": False}
    if address is None:
        kwargs |= {"num_cpus": os.cpu_count() or 1, "include_dashboard": False}
    ray.init(address=address, **kwargs)
    return True


def run_on_ray(jobs: Sequence, trainer: str = "batched", eval_episodes: int = 200, address: str | None = None,
               show_progress: bool = True, finds: bool = False,
               on_result: Callable[[dict], None] | None = None) -> list[dict]:
    """Run every job as Ray tasks (see the module docstring); the result dicts, sorted as run_all sorts them."""
    import ray

    started = init_ray(address)
    try:
        remote = ray.remote(num_cpus=1)(run_unit)
        parts = units(jobs, trainer)
        pending = {remote.remote([jobs[i] for i in part], trainer, eval_episodes, finds): part for part in parts}
        results: list[dict] = []
        with ProgressBar(len(jobs), show_progress, "training (Ray)") as advance:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                part = pending.pop(done[0])
                unit_results, unit_files = ray.get(done[0])
                for i, res, files in zip(part, unit_results, unit_files):
                    job = jobs[i]
                    _write_tree(job.out, files["out"])
                    if job.tensorboard is not None:
                        _write_tree(job.tensorboard, files["tb"])
                    res["out"] = str(job.out)
                    results.append(res)
                    if on_result is not None:
                        on_result(res)
                advance(len(part))
    finally:
        if started:
            ray.shutdown()
    return sorted(results, key=lambda r: (r["obs_mode"], r["task"], r["seed"], r["out"]))


class ProgressBar:
    """A rich progress bar over agents (the CLI's other bars are rich too)."""

    def __init__(self, total: int, show: bool, label: str) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.progress = Progress(TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(), TextColumn("agents"),
                                 TimeElapsedColumn(), disable=not show, transient=False)
        self.total = total

    def __enter__(self):
        self.progress.__enter__()
        task = self.progress.add_task("agents", total=self.total)
        return lambda n: self.progress.advance(task, n)

    def __exit__(self, *exc) -> None:
        self.progress.__exit__(*exc)
