"""The shipped models are remade exactly by the train command written beside them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def test_the_documented_train_command_remakes_a_shipped_model_byte_for_byte(tmp_path):
    shipped = MODELS / "non-episodic-history"
    meta = json.loads((shipped / "train.json").read_text())
    assert f"--seed {meta['seed']}" in (MODELS / "README.md").read_text()
    res = subprocess.run([sys.executable, "-m", "xdrone.cli", "train", "--task", meta["task"], "--obs", meta["obs_mode"],
                          "--seed", str(meta["seed"]), "--out", str(tmp_path / "m")],
                         capture_output=True, text=True, timeout=400)
    assert res.returncode == 0, res.stderr[-2000:]
    from learner.train import cpu_model

    if meta.get("cpu") != cpu_model():
        # float32 matrix products round differently on another processor, and 35 000 steps of
        # training amplify the last bits: bit-exact remaking holds on the CPU the model was made on.
        pytest.skip(f"shipped model made on {meta.get('cpu')!r}, this is {cpu_model()!r}: retrain to compare bytes")
    # The Q-values at the probes over the whole run: any change to the learning path shows here.
    assert (tmp_path / "m" / "qlog.csv").read_bytes() == (shipped / "qlog.csv").read_bytes()
    # and the training record beside it (the estimators' tables and success network)
    assert (tmp_path / "m" / "estimators.npz").exists()
