"""Training jobs and the worker processes that run them: one agent's settings, progress reporting, the pool."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from flightsim.grid import Noise
from learner.dqn.config import PAPER, DQNSettings


@dataclass
class Job:
    """One agent to train."""

    task: str
    obs_mode: str
    seed: int
    out: Path
    steps: int | None = None
    settings: DQNSettings = field(default_factory=lambda: PAPER)
    reward: str | None = None
    """A `learner.task.rewards.REWARDS` name (default: the task's paper reward)."""
    tensorboard: Path | None = None
    """The agent's TensorBoard run folder (`learner.dqn.tensorboard_log`), or None for no curves."""
    noise: Noise | None = None
    """Range-sensor noise and move failures of the training world (`flightsim.grid.Noise`), or None: exact."""


_progress_queue = None


def init_progress_worker(queue) -> None:
    """Set the queue this worker process reports its trained steps to (None: report nowhere)."""
    global _progress_queue
    _progress_queue = queue


def report_progress(n: int) -> None:
    """Report `n` more trained steps to the parent's progress bar, if this worker has a queue."""
    if _progress_queue is not None:
        _progress_queue.put(n)


@contextmanager
def one_blas_thread():
    """Worker processes started inside this block use one BLAS thread (unless the user chose a number).

    Each worker's matrices are small (a few hundred rows), and the workers already fill the cores:
    OpenBLAS's own threads only fight the other workers for them. On this 2-core machine, with two
    workers, that made the fidelity audit's numpy passes 4 to 50 times slower (the more so the
    busier the machine); one thread gives the same numbers (`tests/test_learner_batched_trainer.py`).
    """
    old = os.environ.get("OPENBLAS_NUM_THREADS")
    if old is None:
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("OPENBLAS_NUM_THREADS", None)


@contextmanager
def worker_pool(n_workers: int, ctx, initializer=None, initargs: tuple = ()):
    """A spawn process pool that, once every result is in, does not wait for its workers to exit.

    A worker that has returned its last result still takes about 1.5 s to tear torch and its
    arrays down; nothing waits for that now (the interpreter joins them at exit). On an error the
    pool is shut down as usual, pending work cancelled.
    """
    pool = ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx, initializer=initializer, initargs=initargs)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=False)
