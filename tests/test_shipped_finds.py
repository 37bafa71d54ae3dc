"""The shipped agents' goals of issue 10 (items 3 and 4), measured on the grid (slow: about 10 s)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from stable_baselines3 import DQN

from learner.evaluate import evaluate
from learner.finds import finds_per_1000

pytestmark = pytest.mark.slow
MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


@pytest.mark.parametrize("name", ["non-episodic-history2", "non-episodic-history"])
def test_shipped_non_episodic_model_finds_25_per_1000_steps_on_average_and_10_on_every_seed(name):
    # history2 (the demo's): training seed 0, the first of eight, 7 of which meet this goal; history: chosen
    # among eight training seeds on mailbox seeds 100-119 (1 of 8 met it), kept for comparison.
    meta = json.loads((MODELS / name / "train.json").read_text())
    assert meta["task"] == "non-episodic"
    model = DQN.load(MODELS / name / "model.zip", device="cpu")
    finds = finds_per_1000(model, meta["obs_mode"], seeds=range(20), steps=1000)
    assert sum(finds) / len(finds) >= 25, finds
    assert min(finds) >= 10, finds


def shipped_episodic_evaluation():
    meta = json.loads((MODELS / "episodic-history" / "train.json").read_text())
    assert meta["task"] == "episodic"
    model = DQN.load(MODELS / "episodic-history" / "model.zip", device="cpu")
    return evaluate(model, "episodic", meta["obs_mode"], episodes=1000)


def test_shipped_episodic_model_succeeds_in_99_percent_of_1000_episodes():
    assert shipped_episodic_evaluation().success_rate >= 0.99


@pytest.mark.xfail(strict=True, reason="issue 10 item 4 is open: the shipped episodic agent flies 1.17x the optimal "
                   "path over 1000 episodes; 16 more agents (35 000 and 100 000 steps, lr 1e-3 and 3e-4) gave "
                   "1.17-1.20 (mission_files/models/README.md). Strict: remove the marker once a model meets it.")
def test_shipped_episodic_model_flies_at_most_1_15_times_the_optimal_path():
    assert shipped_episodic_evaluation().mean_ratio <= 1.15
