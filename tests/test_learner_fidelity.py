"""`xdrone fidelity` and the promise behind the station's default: its numbers hold against the truth."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from stable_baselines3 import DQN

from introspection.estimators import DEFAULT
from learner.estimates.fidelity import FidelitySettings, run_fidelity

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"
SHIPPED = sorted(p.name for p in MODELS.iterdir() if (p / "model.zip").exists())
KEYS = ("brier", "brier_skill", "ece", "auroc", "spearman", "ordering_agreement", "seconds_per_decision")


def _xdrone(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "xdrone.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_fidelity_cli_writes_json_csv_and_figures(tmp_path: Path) -> None:
    """The documented outputs, with every score per estimator and one CSV row per state and action."""
    out = tmp_path / "fid"
    res = _xdrone("fidelity", "--model", str(MODELS / "episodic-history"), "--states", "40", "--out", str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    doc = json.loads((out / "fidelity.json").read_text())
    assert doc["default"] == DEFAULT and 0.0 <= doc["base_rate"] <= 1.0 and doc["truth_repeats"] == 1
    for name, m in doc["methods"].items():
        if m["available"]:
            assert all(k in m for k in KEYS), name
    with (out / "fidelity.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 40 * 4 and {r["set"] for r in rows} == {"on-policy", "off-policy"}
    assert (out / "reliability.png").stat().st_size > 1000 and (out / "by_action.png").stat().st_size > 1000
    assert "rollout" in res.stdout and "*" in res.stdout and "claim precision" in res.stdout
    rollout = doc["methods"]["rollout"]
    assert set(rollout["claim_precision"]) == {"all", "success", "steps"}
    assert rollout["claims"]["decisions"] == 2 * 40 and "claim_precision" not in doc["methods"]["paper"]


@pytest.mark.parametrize("args, match", [
    (("--states", "3"), "--states must be at least 10"),
    (("--sigma", "1.5"), "--sigma must lie in"),
    (("--repeats", "0"), "--repeats must be at least 1"),
])
def test_fidelity_bad_options_get_one_line(args: tuple[str, ...], match: str) -> None:
    """Bad input: exit 2, one line naming the option, no traceback."""
    res = _xdrone("fidelity", "--model", str(MODELS / "episodic-history"), *args)
    assert res.returncode == 2 and match in res.stderr and "Traceback" not in res.stderr


def test_fidelity_refuses_a_model_that_is_not_one(tmp_path: Path) -> None:
    """A text file given as the model is named as such."""
    bad = tmp_path / "model.zip"
    bad.write_text("not a model")
    res = _xdrone("fidelity", "--model", str(bad))
    assert res.returncode == 2 and "not a Stable-Baselines3 model" in res.stderr


def test_random_outcomes_are_rolled_out_repeatedly(tmp_path: Path) -> None:
    """With move failures the truth is a share of 16 rollouts per pair, and says so."""
    model = DQN.load(MODELS / "episodic-history" / "model.zip", device="cpu")
    doc = run_fidelity(model, MODELS / "episodic-history", "episodic", "history",
                       FidelitySettings(states=20, sigma=0.1), tmp_path)
    assert doc["truth_repeats"] == 16
    with (tmp_path / "fidelity.csv").open() as f:
        shares = {float(r["true_success"]) * 16 for r in csv.DictReader(f)}
    assert all(abs(v - round(v)) < 1e-3 for v in shares)


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_the_default_is_true_and_the_paper_is_not(name: str, tmp_path: Path) -> None:
    """On held-out states of each shipped model the default is calibrated, beats the base rate and orders
    the actions right; swapped for the paper's method, the Brier score exceeds the base rate's."""
    folder = MODELS / name
    meta = json.loads((folder / "train.json").read_text())
    model = DQN.load(folder / "model.zip", device="cpu")
    doc = run_fidelity(model, folder, meta["task"], meta["obs_mode"], FidelitySettings(states=300, seed=11), tmp_path)
    d = doc["methods"][doc["default"]]
    assert doc["calibration_states"] == 0  # nothing fitted: every state is a test state
    assert d["ece"] <= 0.03
    # (where every outcome is a find, as for non-episodic-history2, both are 0 up to float rounding: 4e-35)
    assert d["brier"] <= doc["base_rate_brier"] + 1e-12
    assert d["ordering_agreement"] is None or d["ordering_agreement"] >= 0.9
    assert doc["methods"]["paper"]["brier"] > doc["base_rate_brier"]
    # the texts' stated orders: nearly every decision makes one and the truth confirms them
    claims = d["claims"]
    print(name, d["claim_precision"], claims["share_with_claims"], claims["all"])
    assert claims["all"]["claims"] > 0 and d["claim_precision"]["all"] >= 0.95
