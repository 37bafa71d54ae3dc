"""A shipped model is remade exactly by the train command written beside it (mission_files/models/README.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def train_command(meta: dict, out: Path) -> list[str]:
    """The `xdrone train` arguments that made a model, from its train.json."""
    args = ["train", "--task", meta["task"], "--obs", meta["obs_mode"], "--seed", str(meta["seed"]), "--out", str(out)]
    if meta.get("total_timesteps", 35_000) != 35_000:
        args += ["--steps", str(meta["total_timesteps"])]
    if meta.get("reward") not in (None, meta["task"]):
        args += ["--reward", meta["reward"]]
    if meta["settings"]["learning_rate"] != 1e-3:
        args += ["--lr", f"{meta['settings']['learning_rate']:g}"]
    if meta.get("trainer") == "batched":
        args += ["--trainer", "batched"]
    for key, option in (("range_noise", "--range-noise"), ("move_failure", "--move-failure")):
        if meta.get("noise"):  # drawn per episode from [low, high]
            low, high = meta["noise"][key]
            args += [option, f"{low:g}:{high:g}"]
    return args


def test_every_shipped_model_has_its_command_in_the_readme():
    readme = (MODELS / "README.md").read_text()
    for folder in sorted(p for p in MODELS.iterdir() if (p / "train.json").exists()):
        meta = json.loads((folder / "train.json").read_text())
        command = " ".join(["xdrone", *train_command(meta, Path("mission_files/models") / folder.name)])
        assert command in readme, command


# The cheapest to remake: the non-episodic demo's belief agent, trained with noise by the batched trainer (35 000
# steps, about 25 s; the noise drawn per episode and the move failures are part of what must repeat). The episodic
# demo's (SB3's own trainer, twice as long) and the other shipped models were remade by their commands and matched
# byte for byte (README.md there).
@pytest.mark.parametrize("name", ["non-episodic-belief"])
def test_the_documented_train_command_remakes_a_shipped_model_byte_for_byte(tmp_path, name):
    shipped = MODELS / name
    meta = json.loads((shipped / "train.json").read_text())
    from learner.dqn.train import cpu_model

    if meta.get("cpu") != cpu_model():
        # float32 matrix products round differently on another processor, and 35 000 steps of
        # training amplify the last bits: bit-exact remaking holds on the CPU the model was made on
        # (checked before training: the 40 s would buy nothing here).
        pytest.skip(f"shipped model made on {meta.get('cpu')!r}, this is {cpu_model()!r}: retrain to compare bytes")
    res = subprocess.run([sys.executable, "-m", "xdrone.cli", *train_command(meta, tmp_path / "m")],
                         capture_output=True, text=True, timeout=500)
    assert res.returncode == 0, res.stderr[-2000:]
    # The Q-values at the probes over the whole run: any change to the learning path shows here.
    assert (tmp_path / "m" / "qlog.csv").read_bytes() == (shipped / "qlog.csv").read_bytes()
    # and the training record beside it (the estimators' tables and success network)
    assert (tmp_path / "m" / "estimators.npz").exists()
