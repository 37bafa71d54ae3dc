"""The shipped agents meet their goals on the grid: finds per 1000 steps, success rate and path length (slow: about 20 s)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from stable_baselines3 import DQN

from learner.experiments.evaluate import evaluate
from learner.experiments.finds import finds_per_1000

pytestmark = pytest.mark.slow
MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


@pytest.mark.parametrize("name", ["non-episodic-belief", "non-episodic-history2", "non-episodic-history"])
def test_shipped_non_episodic_model_finds_25_per_1000_steps_on_average_and_10_on_every_seed(name):
    # history2 (the demo's before non-episodic-belief): training seed 0, the first of eight, 7 of which meet this
    # goal; history: chosen among eight training seeds on mailbox seeds 100-119 (1 of 8 met it), kept for comparison.
    meta = json.loads((MODELS / name / "train.json").read_text())
    assert meta["task"] == "non-episodic"
    model = DQN.load(MODELS / name / "model.zip", device="cpu")
    finds = finds_per_1000(model, meta["obs_mode"], seeds=range(20), steps=1000)
    assert sum(finds) / len(finds) >= 25, finds
    assert min(finds) >= 10, finds


def shipped_episodic_evaluation(name: str):
    meta = json.loads((MODELS / name / "train.json").read_text())
    assert meta["task"] == "episodic"
    model = DQN.load(MODELS / name / "model.zip", device="cpu")
    return evaluate(model, "episodic", meta["obs_mode"], episodes=1000)


@pytest.mark.parametrize("name", ["episodic-belief", "episodic-belief-noise"])
def test_shipped_belief_model_succeeds_in_99_percent_of_1000_episodes_at_most_1_15_times_the_optimal_path(name):
    # episodic-belief: training seed 0, the first of eight; all eight meet this goal (1.067-1.083x,
    # mission_files/models/README.md). episodic-belief-noise: trained with noise, training seed 0 of three.
    res = shipped_episodic_evaluation(name)
    assert res.success_rate >= 0.99 and res.mean_ratio <= 1.15, res


def test_shipped_history_model_succeeds_in_99_percent_of_1000_episodes():
    # The history observation's agent, kept for comparison (it flies about 1.17x the optimal path).
    res = shipped_episodic_evaluation("episodic-history")
    assert res.success_rate >= 0.99, res
