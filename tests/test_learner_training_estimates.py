"""The training-time estimates: recorded without changing the agent, and right on what they count."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import DQN

from learner.task.grid_env import make_grid_env
from learner.task.observation import distance_bins, encode
from learner.policy import DQNMlpPolicy
from learner.dqn.training_estimates import TrainingEstimates, TrainingEstimatesRecorder, state_keys
from protocol.state import Discrete

STEPS, STARTS = 1_200, 300


def _train(task: str, mode: str, recorder: bool, seed: int = 4):
    torch.set_num_threads(1)
    env = make_grid_env(task, mode)
    env.reset(seed=seed)
    model = DQN(DQNMlpPolicy, env, seed=seed, learning_starts=STARTS, device="cpu", verbose=0)
    cfg = env.backend.config
    rec = TrainingEstimatesRecorder(task, mode, cfg.cells, distance_bins(cfg), STARTS, seed) if recorder else None
    model.learn(STEPS, callback=rec)
    return model, rec


@pytest.mark.parametrize("task", ["episodic", "non-episodic"])
def test_recording_does_not_change_the_agent(task: str) -> None:
    """Same seed with and without the recorder: identical network parameters."""
    plain, _ = _train(task, "history", False)
    recorded, rec = _train(task, "history", True)
    for a, b in zip(plain.policy.state_dict().values(), recorded.policy.state_dict().values()):
        assert torch.equal(a, b)
    assert rec.updates > 0


@pytest.mark.parametrize("mode", ["history", "history2", "belief"])
def test_state_keys_invert_the_encoding(mode: str) -> None:
    """Every component of the discrete state comes back from the network input (per row and one by one)."""
    from learner.dqn.training_estimates import state_key

    cfg = make_grid_env("episodic", mode).backend.config
    states = [Discrete(0, 39, 12, -10, -1, 4, 1, (0, 100, 0, 0, 1, 0)),
              Discrete(17, 3, 56, 7, 2, -10, 3, (25, 25, 50, 50, 1600, 78)),
              Discrete(39, 0, 0, 0, 3, belief=(33, 67, 12, 88, 1599, 19)),
              Discrete(5, 6, 7, 1, 0, 10, 0, (100, 0, 100, 0, 3, 1))]
    states = [s.seen_in(mode) for s in states]
    obs = np.stack([encode(mode, s, cfg) for s in states])
    keys = state_keys(obs, mode, cfg.cells, distance_bins(cfg))
    assert [tuple(k) for k in keys] == [s.key(mode) for s in states]
    assert [state_key(o, mode, cfg.cells, distance_bins(cfg)) for o in obs] == [s.key(mode) for s in states]
    pobs = np.stack([encode("paper", s, cfg) for s in states])
    assert [tuple(k) for k in state_keys(pobs, "paper", cfg.cells, distance_bins(cfg))] == [s.key("paper") for s in states]


def test_saved_estimates_load_and_answer(tmp_path) -> None:
    """Visits and successes add up, Q bounds bracket the values seen, the network gives probabilities."""
    model, rec = _train("episodic", "history", True)
    rec.save(tmp_path)
    est = TrainingEstimates.load(tmp_path)
    assert est is not None and est.mode == "history"
    assert est.visits.sum() > 0 and np.all(est.successes <= est.visits)
    key = next(iter(est.keys))
    lo, hi, seen = est.q_bounds(key)
    assert lo <= hi
    assert est.q_bounds((99, 99, 99, 99, 99))[2] == 0  # unseen: global extremes, flagged
    assert np.all((est.memory((99, 99, 99, 99, 99)) == est.base_rate))
    obs = make_grid_env("episodic", "history").reset(seed=1)[0]
    p = est.learned_success(obs[None])
    assert p.shape == (1, 4) and np.all((p > 0) & (p < 1))
    assert TrainingEstimates.load(tmp_path / "nothing") is None


def test_the_per_step_key_equals_the_batch_keys() -> None:
    """The plain-Python key of one observation is the numpy key, on random states of both modes."""
    from learner.dqn.training_estimates import state_key

    cfg = make_grid_env("episodic", "history").backend.config
    rng = np.random.default_rng(0)
    for mode in ("paper", "history"):
        states = [Discrete(int(rng.integers(40)), int(rng.integers(40)), int(rng.integers(57)),
                           int(rng.integers(-10, 11)) if mode == "history" else 0,
                           int(rng.integers(-1, 4)) if mode == "history" else -1) for _ in range(300)]
        obs = np.stack([encode(mode, s, cfg) for s in states])
        batch = state_keys(obs, mode, cfg.cells, distance_bins(cfg))
        assert [state_key(o, mode, cfg.cells, distance_bins(cfg)) for o in obs] == [tuple(k) for k in batch]
