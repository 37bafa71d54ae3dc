"""`xdrone ARGS` in the test's own process: the same main() the console script calls, without a subprocess's
seconds of imports. For bad-input and short commands; anything that must be a real process (signals, exit
through `entry()`, trainings, missions) stays a subprocess, as `train_small` runs one."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from types import SimpleNamespace

XDRONE = [sys.executable, "-m", "xdrone.cli"]


def run_in_process(*args: str) -> SimpleNamespace:
    """Run `xdrone ARGS`; returncode, stdout and stderr as subprocess.run would give them."""
    from xdrone.cli import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's usage errors, --help, --version
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def one_line_error(res, *words: str) -> str:
    """Assert `res` (a run's result) is exit 2 with one line on stderr holding every word, no traceback; that line."""
    assert res.returncode == 2, res.stdout + res.stderr
    err = res.stderr.strip()
    assert err.count("\n") == 0 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in err, err
    return err


def train_small(out: Path, *args: str) -> Path:
    """`xdrone train ARGS` as a real process, 2000 steps of the batched trainer, seed 1, 5 evaluation episodes."""
    res = subprocess.run([*XDRONE, "train", *args, "--steps", "2000", "--seed", "1", "--trainer", "batched",
                          "--eval-episodes", "5", "--out", str(out)], capture_output=True, text=True, timeout=280)
    assert res.returncode == 0, res.stderr
    return out


def load_trained(out: Path, task: str, mode: str, obs_size: int):
    """The agent and training estimates `train_small` saved, checked to load back as `task` with observation `mode`."""
    from learner.dqn.model_io import load_agent
    from learner.dqn.training_estimates import TrainingEstimates

    meta = json.loads((out / "train.json").read_text())
    assert meta["obs_mode"] == mode and f"--obs {mode}" in meta["command"]
    agent = load_agent(out)
    assert (agent.obs_mode, agent.task) == (mode, task) and agent.model.observation_space.shape == (obs_size,)
    est = TrainingEstimates.load(out)
    assert est.mode == mode
    return agent, est
