"""The soak, short: two simulated minutes of the soak mission with memory sampling.

The two-hour run is bench/faults_soak.py. Here: the launcher samples the resident memory of the
three processes against simulated time, no process's memory runs away after the first 45 simulated
seconds, every decision is in the tlog, and `xdrone replay` regenerates the live explanations.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from xdrone.scenario.file import load_scenario
from xdrone.scenario.launcher import run_scenario
from xdrone.scenario.memory import memory_growth, rss_kb
from xdrone.scenario.processes import XDRONE
from xdrone.scenario.report import build_report

ROOT = Path(__file__).resolve().parents[1]


def test_rss_of_this_process_and_of_none():
    kb = rss_kb(os.getpid())
    assert kb is not None and kb > 10_000  # a Python with numpy loaded: tens of MiB
    assert rss_kb(2**22 + 12345) is None  # no such process (above the kernel's pid_max default)


@pytest.mark.slow
def test_a_few_simulated_minutes_of_the_soak(tmp_path):
    s = load_scenario(ROOT / "mission_files" / "soak-non-episodic.toml")
    s.run.steps = 60  # about 2 simulated minutes
    s.mission.timeout_s = 120
    run = run_scenario(s, tmp_path / "soak", memory_period_s=0.1)  # the flight may take only seconds
    report = build_report(s, run)
    assert report["passed"] and run.pilot_code == 0, report["checks"]
    flown = json.loads(run.flight_log.read_text())["steps"]
    assert len(flown) == 60 and flown[-1]["time_s"] - flown[0]["time_s"] > 90  # simulated seconds
    # the sampler saw all three processes, against simulated time that only goes forward
    timed = [m for m in run.memory if m.sim_s is not None]
    # The pilot ends after its last step, and a loaded machine samples it gone more than once before the launcher
    # stops sampling: all three in every sample until then, and the pilot not back after it.
    full = [set(m.rss_kb) == {"vehicle", "station", "pilot"} for m in timed]
    ended = full.index(False) if False in full else len(full)
    assert ended >= 5 and not any(full[ended:]), timed[ended - 1:ended + 2]
    assert all({"vehicle", "station"} <= set(m.rss_kb) for m in timed)
    assert [m.sim_s for m in timed] == sorted(m.sim_s for m in timed)
    growth = memory_growth(run.memory, ("vehicle", "station", "pilot"), flown[0]["time_s"] + 45)
    for name, g in growth.items():
        assert g["growth"] is not None and g["growth"] <= 0.10, (name, g)
    # every decision in the tlog; the replay regenerates the live texts
    assert report["decisions"]["in_tlog"] == report["decisions"]["flown"] == 60
    rep = subprocess.run([*XDRONE, "replay", str(run.tlog), "--json", str(tmp_path / "r.json")],
                         capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stderr
    doc = json.loads((tmp_path / "r.json").read_text())
    live = [t["text"] for t in doc["statustexts"] if (t["sysid"], t["compid"]) == (s.station.sysid, 190)]
    assert live and live == [text for d in doc["decisions"] for text in (d["short"], d["long"])]
    assert doc["summary"]["decisions"] == 60
