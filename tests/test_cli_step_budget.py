"""The mission's step budget: `[run] step_budget = K` / `xdrone fly --step-budget K` ends the search at K steps,
and the estimates judge success within what is left of it."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from introspection.replay import iter_log
from protocol.decision import Decision, is_decision
from xdrone.scenario.file import ScenarioError, load_scenario
from xdrone.scenario.launcher import pilot_args

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"
XDRONE = [sys.executable, "-m", "xdrone.cli"]
MISSION = """
[mission]
name = "budget"
task = "{task}"
seed = 5
model = "model.zip"
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[35.5, 35.5]]
[flight]
start = [5, 5]
[run]
{run}
"""


@pytest.fixture
def folder(tmp_path):
    shutil.copy(MODEL, tmp_path / "model.zip")
    return tmp_path


def write(folder: Path, task: str, run: str) -> Path:
    path = folder / "m.toml"
    path.write_text(MISSION.format(task=task, run=run))
    return path


def test_the_budget_loads_and_reaches_the_pilot(folder):
    s = load_scenario(write(folder, "episodic", "step_budget = 25"))
    assert s.run.step_budget == 25
    args = pilot_args(s, "udpout:127.0.0.1:1", folder / "f.json")
    assert args[args.index("--step-budget") + 1] == "25"
    assert "--step-budget" not in pilot_args(load_scenario(write(folder, "episodic", "")), "udpout:x:1", folder)
    # a budget ends a non-episodic search on its own
    assert load_scenario(write(folder, "non-episodic", "step_budget = 40")).run.step_budget == 40


@pytest.mark.parametrize("run, message", [("step_budget = -3", r"run.step_budget must be 0 \(no budget\) or a number"),
                                          ("step_budget = 2.5", "run.step_budget must be an integer"),
                                          ('step_budget = "25"', "run.step_budget must be an integer")])
def test_a_bad_budget_is_one_line_naming_the_field(folder, run, message):
    path = write(folder, "episodic", run)
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path)
    res = subprocess.run([*XDRONE, "mission", str(path)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and res.stderr.strip().count("\n") == 0
    assert "run.step_budget" in res.stderr and str(path) in res.stderr and "Traceback" not in res.stderr


def test_fly_refuses_a_budget_below_one_in_one_line():
    res = subprocess.run([*XDRONE, "fly", "--model", "nowhere.zip", "--step-budget", "0"], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == ["xdrone fly: error: --step-budget must be at least 1, got 0"]


@pytest.mark.slow
def test_the_search_ends_at_the_budget_and_the_horizon_counts_down(folder):
    """Episodic, the mailbox 60 moves away and a budget of 6: six decisions, each looking 6 - step ahead."""
    path = write(folder, "episodic", "step_budget = 6")
    out = folder / "out"
    res = subprocess.run([*XDRONE, "mission", str(path), "--out", str(out), "--no-review"], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["steps"] == 6 and report["finds"] == 0 and report["ended_by"] == "step budget"
    assert report["artefacts"]["review"] is None and not (out / "review.html").exists()  # --no-review
    line = "search ended at step 6: the step budget of 6 steps is spent"
    assert report["end_line"] == line and line in (out / "pilot.log").read_text().splitlines()
    decisions = [Decision.from_message(m) for m in iter_log(out / "session.tlog") if is_decision(m)]
    assert [d.step for d in decisions] == list(range(6))
    assert [d.steps_left for d in decisions] == [6, 5, 4, 3, 2, 1]
    assert all(d.budget_limited and not d.battery_limited for d in decisions)
    # 60 moves from the mailbox with at most 6 to go: no move can succeed within the budget
    assert all(max(d.estimates.rollout_success) == 0.0 for d in decisions)


def test_estimates_off_reaches_the_pilot_and_a_bad_value_names_the_field(folder):
    on = pilot_args(load_scenario(write(folder, "episodic", "")), "udpout:127.0.0.1:1", folder / "f.json")
    off = pilot_args(load_scenario(write(folder, "episodic", "estimates = false")), "udpout:127.0.0.1:1",
                     folder / "f.json")
    assert "--no-estimates" not in on and "--no-estimates" in off
    with pytest.raises(ScenarioError, match="run.estimates must be true or false"):
        load_scenario(write(folder, "episodic", 'estimates = "no"'))
