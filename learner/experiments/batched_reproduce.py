"""The paper's protocol with the batched trainer: a drop-in for `learner.experiments.reproduce.run_all`.

`run_all_batched(jobs, n_jobs, eval_episodes, show_progress)` takes the jobs of
`learner.experiments.reproduce.plan` and returns the same per-agent dicts as `run_all` (so `summarise`, the
figures and results.json work unchanged), with the same files per agent: model.zip, qlog.csv,
train.json (from `learner.batched.dqn`), problog.csv and the fidelity audit. The jobs are split
into `n_jobs` contiguous chunks, one worker process each (2 cores: one chunk per core); a worker
trains its chunk as one batch per compatible group, then evaluates and audits each agent as
`run_job` does. An agent's result does not depend on the chunk it lands in
(`tests/test_learner_batched_trainer.py`).
"""

from __future__ import annotations

import multiprocessing as mp
from typing import Sequence

from learner.batched.dqn import JobLike
from learner.dqn.jobs import init_progress_worker, one_blas_thread, report_progress, worker_pool  # progress as run_all's


def chunks(jobs: Sequence[JobLike], n: int) -> list[list[JobLike]]:
    """`jobs` cut into at most `n` contiguous chunks of near-equal size (plan() order keeps a task together)."""
    n = max(1, min(n, len(jobs)))
    size, extra = divmod(len(jobs), n)
    out, start = [], 0
    for i in range(n):
        end = start + size + (i < extra)
        out.append(list(jobs[start:end]))
        start = end
    return [c for c in out if c]


def finish_job(job: JobLike, model_path, rows: list, eval_episodes: int = 200, finds: bool = False) -> dict:
    """What `run_job` does after training (`learner.experiments.reproduce.finish_job`, the one implementation)."""
    from learner.experiments.reproduce import finish_job as finish

    return finish(job, model_path, rows, eval_episodes, finds)


def run_chunk(jobs: list[JobLike], eval_episodes: int = 200, finds: bool = False) -> list[dict]:
    """Train a chunk of jobs batched, then evaluate each agent (runs in a worker process)."""
    from learner.batched.dqn import train_agents_batched

    trained = train_agents_batched(jobs, progress=report_progress)
    return [finish_job(job, res.model_path, res.rows, eval_episodes, finds) for job, res in zip(jobs, trained)]


def run_all_batched(jobs: Sequence[JobLike], n_jobs: int = 2, eval_episodes: int = 200,
                    show_progress: bool = True) -> list[dict]:
    """`run_all` with the batched trainer: `n_jobs` worker processes, one batched chunk each."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    total = sum(j.steps or j.settings.total_timesteps for j in jobs)
    ctx = mp.get_context("spawn")  # as run_all: no forked torch state, the parent stays torch-free
    queue = ctx.Manager().Queue()
    results: list[dict] = []
    columns = (TextColumn("[bold]training (batched)"), BarColumn(), MofNCompleteColumn(), TextColumn("steps"),
               TimeElapsedColumn(), TimeRemainingColumn())
    parts = chunks(jobs, n_jobs)
    with Progress(*columns, disable=not show_progress, transient=False) as bar, one_blas_thread(), \
            worker_pool(len(parts), ctx, init_progress_worker, (queue,)) as pool:
        task_id = bar.add_task("train", total=total)
        pending = {pool.submit(run_chunk, part, eval_episodes) for part in parts}
        while pending:
            while not queue.empty():
                bar.advance(task_id, queue.get())
            for f in [f for f in pending if f.done()]:
                results.extend(f.result())
                pending.discard(f)
            if pending:
                try:
                    bar.advance(task_id, queue.get(timeout=0.2))
                except Exception:  # queue.Empty (or a closed manager at shutdown): poll again
                    pass
        bar.update(task_id, completed=total)
    return sorted(results, key=lambda r: (r["obs_mode"], r["task"], r["seed"]))
