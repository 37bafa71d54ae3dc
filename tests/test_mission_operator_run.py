"""A mission run as a user runs it: each explanation printed as it comes, a summary in words, and one step
numbering in every output (pilot.log, station.log, decisions.csv, report.json, `why`)."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
XDRONE = [sys.executable, "-m", "xdrone.cli"]


@pytest.fixture(scope="module")
def demo_mission(tmp_path_factory):
    out = tmp_path_factory.mktemp("mission") / "out"
    res = subprocess.run([*XDRONE, "mission", str(ROOT / "mission_files" / "demo-episodic.toml"), "--out", str(out)],
                         capture_output=True, text=True, timeout=280)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res, out, json.loads((out / "report.json").read_text())


def test_each_explanation_is_printed_once_as_it_comes_before_the_summary(demo_mission):
    res, out, report = demo_mission
    lines = res.stdout.splitlines()
    shown = [int(m.group(1)) for line in lines if (m := re.match(r"  #(\d+) ", line))]
    assert shown == list(range(report["steps"])) and report["steps"] >= 10
    summary = next(i for i, line in enumerate(lines) if line.startswith(f"{report['steps']} steps, "))
    last_shown = max(i for i, line in enumerate(lines) if line.startswith("  #"))
    assert last_shown < summary


def test_the_summary_reads_as_text(demo_mission):
    res, out, report = demo_mission
    checks = [line for line in res.stdout.splitlines() if line.startswith("  [")]
    assert len(checks) == len(report["checks"]) and not any("{" in c or "[]" in c for c in checks)
    found = next(c for c in checks if "found within steps" in c)
    assert f"at most 60 steps, got {report['steps']} (the find at step {report['steps'] - 1})" in found
    assert f"decisions: {out / 'decisions.csv'}" in res.stdout


def test_one_step_numbering_in_every_output(demo_mission):
    res, out, report = demo_mission
    n = report["steps"]
    pilot = [int(m.group(1)) for line in (out / "pilot.log").read_text().splitlines()
             if (m := re.match(r"step +(\d+): ", line))]
    station = [int(m.group(1)) for line in (out / "station.log").read_text().splitlines()
               if (m := re.match(r"Step (\d+): ", line))]
    with (out / "decisions.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert pilot == station == [int(r["step"]) for r in rows] == list(range(n))
    # the finding move: FOUND on the pilot's line of the step report.json names
    assert report["found_steps"] == [n - 1]
    found_line = next(line for line in (out / "pilot.log").read_text().splitlines() if "FOUND" in line)
    assert found_line.startswith(f"step {n - 1:3d}: ")
    assert "waiting for a heartbeat on udpout:127.0.0.1:" in (out / "pilot.log").read_text()


def test_why_asks_about_the_step_the_outputs_show(demo_mission):
    res, out, report = demo_mission
    with (out / "decisions.csv").open() as f:
        row = list(csv.DictReader(f))[report["found_steps"][0]]
    instead = "left" if row["action"] != "left" else "right"
    why = subprocess.run([*XDRONE, "why", str(out / "session.tlog"), "--step", row["step"], "--instead", instead],
                         capture_output=True, text=True, timeout=60)
    assert why.returncode == 0, why.stderr
    assert why.stdout.startswith(f"Step {row['step']}, why not {instead}?")


def test_mission_out_of_this_run_refuses_without_force(demo_mission):
    res, out, report = demo_mission
    again = subprocess.run([*XDRONE, "mission", str(ROOT / "mission_files" / "demo-episodic.toml"), "--out", str(out)],
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "already holds a run" in again.stderr and "--force" in again.stderr
    assert json.loads((out / "report.json").read_text()) == report


def test_quiet_prints_no_explanation_lines(tmp_path):
    # the demo's episodic mission cut to a budget of 8 steps: enough decisions to print, in a quarter of the flight
    short = tmp_path / "short.toml"
    text = (ROOT / "mission_files" / "demo-episodic.toml").read_text()
    text = text.replace('model = "models/', f'model = "{ROOT / "mission_files" / "models"}/')
    text = text.replace("[run]\n", "[run]\nstep_budget = 8\n").split("[expect]")[0]
    short.write_text(text)
    res = subprocess.run([*XDRONE, "mission", str(short), "--out", str(tmp_path / "out"), "--quiet"],
                         capture_output=True, text=True, timeout=280)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["explanations"] == report["steps"] > 0  # the station explained every decision ...
    assert not any(line.startswith("  #") for line in res.stdout.splitlines())  # ... and none was printed
