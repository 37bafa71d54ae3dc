"""End to end: vehicle, ground station and pilot as processes over UDP, as `xdrone mission` runs them."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "mission_files" / "models"
XDRONE = [sys.executable, "-m", "xdrone.cli"]


def mission(tmp_path: Path, text: str, *extra: str, timeout: float = 240) -> tuple[subprocess.CompletedProcess, dict, Path]:
    path = tmp_path / "m.toml"
    path.write_text(text)
    out = tmp_path / "out"
    res = subprocess.run([*XDRONE, "mission", str(path), "--out", str(out), *extra], capture_output=True, text=True,
                         timeout=timeout)
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
    return res, report, out


def test_agent_finds_the_mailbox_through_the_full_stack(tmp_path):
    res, report, out = mission(tmp_path, f"""
[mission]
name = "e2e"
task = "episodic"
seed = 5
model = "{MODELS / 'episodic-history' / 'model.zip'}"
[world]
mailboxes = [[16.5, 14.5]]
[flight]
start = [10, 10]
[sensors]
range_noise = 0  # exact: the history agent reads one range change, and at 0.3 m it took 40 moves for this 10-move path
[expect]
found_within_steps = 30
never_outside_fence = true
min_explanations = 5
""")
    assert res.returncode == 0, res.stdout + res.stderr
    assert report["passed"] and report["finds"] == 1
    assert report["found_steps"][0] <= 30
    assert report["ended_by"] == "episodes" and report["end_line"] == ""  # its goal, not the vehicle, ended it
    flight = json.loads((out / "flight.json").read_text())
    last = flight["steps"][-1]
    assert last["found"] and abs(last["north"] - 16.5) < 0.2 and abs(last["east"] - 14.5) < 0.2
    assert last["reward"] == pytest.approx(100.9)
    # a mission holds the vehicle's clock from boot (xdrone vehicle --lockstep), so a seeded mission repeats
    assert flight["lockstep"]["active"] and flight["lockstep"]["repeatable"]
    # every decision was explained live, and the replay regenerates exactly the live texts
    assert report["explanations"] == report["steps"] == len(flight["steps"])
    assert report["replay"]["live_match"] is True
    assert report["monitor_texts_seen"] >= report["steps"]
    assert (out / "path.png").stat().st_size > 20_000
    rep = subprocess.run([*XDRONE, "replay", str(out / "session.tlog"), "--json", str(tmp_path / "r.json")],
                         capture_output=True, text=True, timeout=60)
    assert rep.returncode == 0, rep.stderr
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["summary"]["decisions"] == report["steps"]
    live = [t["text"] for t in doc["statustexts"] if (t["sysid"], t["compid"]) == (1, 190)]
    regenerated = [text for d in doc["decisions"] for text in (d["short"], d["long"])]
    assert len(live) == 2 * report["steps"] and live == regenerated
    assert doc["summary"]["live_match"] is True
    # the mission's decisions.csv: one record per decision, with the claims its text makes
    with (out / "decisions.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == [d["step"] for d in doc["decisions"]]
    claims = [json.loads(r["claims"]) for r in rows]
    # (most decisions order some moves; the first ones, before the pilot has measured its sensor, may not: the
    # share over many flights is xdrone fidelity --flight's figure, not one flight's)
    assert claims == [d["claims"] for d in doc["decisions"]] and sum(map(bool, claims)) >= 0.5 * len(rows)
    assert all(set(c) == {"better", "worse", "measure", "difference", "stderr"} for row in claims for c in row)
    assert all(r["belief"] for r in rows) and report["artefacts"]["decisions_csv"] == str(out / "decisions.csv")
    # the review page beside the tlog, readable offline: every decision's short text is in it
    page = (out / "review.html").read_text()
    assert report["artefacts"]["review"] == str(out / "review.html") and "<script" in page and "<script src=" not in page
    assert all(json.dumps(d["short"])[1:-1] in page for d in doc["decisions"])


def test_pilot_against_a_vehicle_that_refuses_a_move(tmp_path):
    (tmp_path / "fence.parm").write_text("# a fence that ends at 25 m east, inside the task's square\nFENCE_E_MAX 25\n")
    res, report, out = mission(tmp_path, f"""
[mission]
name = "refuse"
task = "episodic"
model = "{MODELS / 'episodic-history' / 'model.zip'}"
[vehicle]
params = "fence.parm"
[world]
mailboxes = [[20.5, 35.5]]
[flight]
start = [20, 22]
[run]
steps = 6
[expect]
never_outside_fence = true
""")
    assert res.returncode == 0, res.stdout + res.stderr
    flight = json.loads((out / "flight.json").read_text())
    refused = [s for s in flight["steps"] if s["refused"]]
    assert refused, "the agent flew east into the 25 m fence and the vehicle should have refused"
    assert all(s["reward"] == pytest.approx(-100.1) for s in refused)
    assert all(s["east"] <= 25.2 for s in flight["steps"])
    assert any(r.startswith("Fence") for r in flight["refusals"])
    assert report["refused_moves"] == len(refused)


def test_failed_expectation_exits_1(tmp_path):
    res, report, _ = mission(tmp_path, f"""
[mission]
name = "fail"
task = "episodic"
model = "{MODELS / 'episodic-paper' / 'model.zip'}"
[world]
mailboxes = [[35.5, 35.5]]
[flight]
start = [2, 2]
[run]
steps = 3
[expect]
found_within_steps = 3
""")
    assert res.returncode == 1
    assert not report["passed"]
    assert [c["name"] for c in report["checks"] if not c["passed"]] == ["found within steps"]
    assert "FAIL" in res.stdout


def test_the_demo_flies_both_missions(demo_run):
    """`xdrone demo` as `make demo` runs it (line output instead of the live view)."""
    out, res = demo_run.out, demo_run
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    episodic = json.loads((out / "demo-episodic" / "report.json").read_text())
    non_episodic = json.loads((out / "demo-non-episodic" / "report.json").read_text())
    assert episodic["passed"] and non_episodic["passed"]
    assert episodic["finds"] == 1
    # every flown decision carried the pilot's estimates, so the station showed the default method
    assert episodic["replay"]["methods"] == ["rollout"] and non_episodic["replay"]["methods"] == ["rollout"]
    # The non-episodic run flies all its steps on a layout drawn for this run (and says which), and
    # every decision is explained; its min_finds = 1 holds on every layout (measured on the grid on 200, at 0.3 m).
    assert non_episodic["steps"] == 100 and non_episodic["explanations"] >= 100
    # Both fly the missions' default range sensor (0.3 m of noise, which the pilot learns from the readings), the
    # non-episodic one with the agent trained with noise.
    flights = {name: json.loads((out / name / "flight.json").read_text())
               for name in ("demo-episodic", "demo-non-episodic")}
    assert all(0.2 < f["learned"]["range_sigma"][0] < 0.45 for f in flights.values()), {
        name: f["learned"]["range_sigma"] for name, f in flights.items()}
    assert flights["demo-non-episodic"]["obs_mode"] == "belief"
    assert non_episodic["model"].endswith("non-episodic-belief/model.zip")
    assert non_episodic["finds"] == len(non_episodic["found_steps"]) >= 1
    assert len(non_episodic["drawn"]) == 1 and non_episodic["drawn"][0].startswith("world.mailbox_seed = ")
    assert "drawn at random: world.mailbox_seed = " in res.stdout
    for name in ("demo-episodic", "demo-non-episodic"):
        assert (out / name / "session.tlog").stat().st_size > 0
        assert (out / name / "path.png").exists() and (out / name / "review.html").stat().st_size > 0
    assert "demo finished" in res.stdout
