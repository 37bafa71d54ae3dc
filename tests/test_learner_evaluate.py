"""The evaluation (learner/experiments/evaluate.py) moves all episodes at once: it equals stepping each environment."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import DQN

from learner.experiments.evaluate import EVAL_SEED, evaluate, optimal_steps
from learner.task.grid_env import make_grid_env
from learner.policy import q_values

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def _stepped(model, task: str, mode: str, episodes: int, seed: int, limit: int = 150) -> dict:
    """The evaluation as it was written first: one Gymnasium environment per episode, stepped one by one."""
    envs = [make_grid_env(task, mode, max_episode_steps=limit) for _ in range(episodes)]
    obs = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])
    optimal = np.array([optimal_steps(e) for e in envs], dtype=float)
    steps = np.full(episodes, -1)
    active = np.ones(episodes, dtype=bool)
    for t in range(1, limit + 1):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        for i, a in zip(idx, q_values(model, obs[idx]).argmax(axis=1)):
            o, _, _, _, info = envs[i].step(int(a))
            obs[i] = o
            if info["found"]:
                steps[i], active[i] = t, False
            elif t >= limit:
                active[i] = False
    ok = steps > 0
    return {"episodes": episodes, "success_rate": float(ok.mean()),
            "mean_steps": float(steps[ok].mean()) if ok.any() else None,
            "mean_optimal": float(optimal[ok].mean()) if ok.any() else None,
            "mean_ratio": float((steps[ok] / np.maximum(optimal[ok], 1)).mean()) if ok.any() else None}


@pytest.fixture
def one_thread():
    """As in the training workers (train_agent's threads=1); 2 threads fight over a busy machine's cores."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.parametrize("name, task, mode, seed", [
    ("episodic-history", "episodic", "history", EVAL_SEED),
    ("episodic-belief", "episodic", "belief", EVAL_SEED),
    ("episodic-paper", "episodic", "paper", 17),  # mostly failures: the time limit is covered
    ("non-episodic-history", "non-episodic", "history", EVAL_SEED),
])
def test_batched_evaluation_equals_stepping_the_environments(name, task, mode, seed, one_thread):
    model = DQN.load(MODELS / name / "model.zip", device="cpu")
    got = evaluate(model, task, mode, episodes=80, seed=seed).as_dict()
    assert got == _stepped(model, task, mode, 80, seed)
    assert 0 < got["success_rate"]
