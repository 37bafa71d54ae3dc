"""Evaluation and finds in a noisy world: the env-stepped path agrees with the batched one at no noise, and noise costs."""

from __future__ import annotations

from pathlib import Path

import pytest
from stable_baselines3 import DQN

from flightsim.grid import Noise
from learner.experiments.evaluate import evaluate, evaluate_noisy
from learner.experiments.finds import finds_noisy, finds_per_1000

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


@pytest.fixture(scope="module")
def episodic():
    return DQN.load(MODELS / "episodic-history" / "model.zip", device="cpu")


def test_a_zero_noise_world_evaluates_as_the_exact_one(episodic):
    """The same episodes (starts, mailboxes), the same greedy moves: the same figures."""
    assert evaluate_noisy(episodic, "episodic", "history", Noise(), episodes=60) == evaluate(episodic, "episodic", "history", episodes=60)


def test_zero_noise_finds_are_the_exact_worlds():
    model = DQN.load(MODELS / "non-episodic-history2" / "model.zip", device="cpu")
    assert finds_noisy(model, "history2", [0, 1, 2], 300, Noise()) == finds_per_1000(model, "history2", [0, 1, 2], 300)


def test_range_noise_costs_the_exact_agent_moves(episodic):
    """An agent trained on an exact sensor needs more moves on the same episodes with 1 m noise."""
    exact = evaluate(episodic, "episodic", "history", episodes=60)
    noisy = evaluate_noisy(episodic, "episodic", "history", Noise((1.0, 1.0)), episodes=60)
    assert noisy.mean_ratio > exact.mean_ratio * 1.1
