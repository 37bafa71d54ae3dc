"""The shipped non-episodic agent keeps finding: issue 10 item 3's goal, measured on the grid."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from stable_baselines3 import DQN

from learner.finds import finds_per_1000

pytestmark = pytest.mark.slow
SHIPPED = Path(__file__).resolve().parents[1] / "mission_files" / "models" / "non-episodic-history"


@pytest.mark.xfail(strict=True, reason="issue 10 item 3 is open: the shipped non-episodic agent (the paper's reward, "
                   "35 000 steps) finds 0.2 per 1000 steps; the best variant trained so far 27.6 on average, "
                   "min 3 (mission_files/models/README.md). Strict: this turns into a failure, and the marker "
                   "must go, once a model that meets the goal is shipped.")
def test_shipped_non_episodic_model_finds_25_per_1000_steps_on_average_and_10_on_every_seed():
    meta = json.loads((SHIPPED / "train.json").read_text())
    assert meta["task"] == "non-episodic"
    model = DQN.load(SHIPPED / "model.zip", device="cpu")
    finds = finds_per_1000(model, meta["obs_mode"], seeds=range(20), steps=1000)
    assert sum(finds) / len(finds) >= 25, finds
    assert min(finds) >= 10, finds
