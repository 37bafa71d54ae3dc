"""Training one DQN agent on a grid task, with the Q-value probes logged."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import CallbackList

from flightsim.grid import Noise
from learner.dqn.config import PAPER, PROBE_INTERVAL, DQNSettings, learning_starts_for
from learner.task.grid_env import make_grid_env
from learner.policy import DQNMlpPolicy
from learner.dqn.probes import QProbeCallback, default_probes, probe_observations
from learner.task.observation import distance_bins
from learner.task.search_env import check_task
from learner.dqn.training_estimates import TrainingEstimatesRecorder
from learner.task.observation import check_mode


@dataclass
class TrainResult:
    """Where one run's artefacts are, and the logged probe rows."""

    model_path: Path
    qlog_path: Path
    rows: list


def train_agent(task: str, obs_mode: str, seed: int, out: Path, settings: DQNSettings = PAPER,
                steps: int | None = None, progress: Callable[[int], None] | None = None,
                threads: int = 1, reward: str | None = None, tensorboard: Path | None = None,
                noise: Noise | None = None) -> TrainResult:
    """Train one agent (the paper's settings and reward unless given); save the model, the probe log and the settings.

    `tensorboard`: a run folder for SB3's scalars and our finds rate (`learner.dqn.tensorboard_log`); `noise`: the
    training world's range noise and move failures (`flightsim.grid.Noise`; default exact)."""
    check_task(task)
    check_mode(obs_mode)
    # One thread per agent: the 64x64 network is far too small to gain from intra-op threads,
    # and parallel agents (xdrone reproduce --jobs) would otherwise fight over the cores.
    torch.set_num_threads(threads)
    total = steps if steps is not None else settings.total_timesteps
    learning_starts = learning_starts_for(settings, steps)
    env = make_grid_env(task, obs_mode, reward=reward, noise=noise)
    env.reset(seed=seed)
    kwargs = settings.dqn_kwargs() | {"learning_starts": learning_starts}
    # Not Adam's fused kernel: it would be about a tenth faster per gradient step, but its floating
    # point differs in the last bits, and then a seed no longer remakes the shipped models exactly.
    model = DQN(DQNMlpPolicy, env, seed=seed, verbose=0, device="cpu", **kwargs)
    probes = default_probes(env.backend.config)
    out.mkdir(parents=True, exist_ok=True)
    cb = QProbeCallback(probes, probe_observations(probes, obs_mode, env.backend.config),
                        episodic=(task == "episodic"), interval=PROBE_INTERVAL, start=learning_starts,
                        csv_path=out / "qlog.csv", progress=progress)
    cfg = env.backend.config
    # The success estimators that need the training (docs: README, method section); it draws from
    # its own random streams, so the agent trained is the same with or without it.
    recorder = TrainingEstimatesRecorder(task, obs_mode, cfg.cells, distance_bins(cfg), learning_starts, seed)
    callbacks = [cb, recorder]
    if tensorboard is not None:
        from learner.dqn.tensorboard_log import sb3_callback, sb3_logger

        model.set_logger(sb3_logger(Path(tensorboard)))
        callbacks.append(sb3_callback(task == "episodic"))
    model.learn(total_timesteps=total, callback=CallbackList(callbacks))
    model_path = out / "model.zip"
    model.save(model_path)
    recorder.save(out)
    meta = {"task": task, "obs_mode": obs_mode, "reward": env.reward, "seed": seed, "total_timesteps": total,
            "learning_starts": learning_starts, "settings": settings.as_dict(),
            "probes": [p.__dict__ for p in probes], "cpu": cpu_model()}
    if noise is not None:
        meta["noise"] = noise.as_dict()
    (out / "train.json").write_text(json.dumps(meta, indent=2))
    return TrainResult(model_path, out / "qlog.csv", cb.rows)


def cpu_model() -> str:
    """The processor's name: float32 results, and so a seed's exact model, depend on it."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or platform.machine()
