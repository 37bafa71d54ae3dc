"""The faults-lossy mission (20 % loss, 100 ms +- 20 ms on every link) loses no decision: resent until acknowledged.

Each case is a real `xdrone mission` (vehicle, station and pilot processes, a fault-injecting relay per link) of
mission_files/faults-lossy.toml with the link faults of one seed; before the pilot resent its decisions, the
first seed lost 4 of 16 (the station never explained them, the tlog lacked them). The suite flies the harshest
case (30 % loss); bench/decision_delivery.py flies fault seeds 1-3 at 20 % and seed 1 at 30 % and prints the table.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from xdrone.scenario.processes import XDRONE

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "mission_files" / "faults-lossy.toml"


def lossy_mission(tmp_path: Path, seed: int, loss: int) -> Path:
    """faults-lossy.toml with the fault pattern of `seed` and `loss` percent on every link."""
    text = MISSION.read_text()
    text = re.sub(r'model = "models/', f'model = "{MISSION.parent}/models/', text)
    text = re.sub(r"^loss = \d+$", f"loss = {loss}\nseed = {seed}", text, flags=re.M)
    path = tmp_path / f"lossy-{loss}-{seed}.toml"
    path.write_text(text)
    return path


def fly_lossy(folder: Path, seed: int, loss: int) -> tuple[subprocess.CompletedProcess, dict, Path]:
    """Fly faults-lossy with the link faults of `seed` and `loss` percent: (the run, its report ({} if none), out)."""
    out = folder / "out"
    res = subprocess.run([*XDRONE, "mission", str(lossy_mission(folder, seed, loss)), "--out", str(out),
                          "--no-review"], capture_output=True, text=True, timeout=420)
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
    return res, report, out


@pytest.mark.slow
def test_a_lossy_mission_loses_no_decision_and_flies_no_move_twice(tmp_path):
    res, report, out = fly_lossy(tmp_path, 1, 30)
    assert res.returncode == 0 and report.get("passed"), res.stdout[-3000:] + res.stderr[-2000:]
    d = report["decisions"]
    assert d["lost"] == 0 and d["in_tlog"] == d["flown"] == report["steps"] and d["duplicated_in_tlog"] == 0, d
    assert report["explanations"] == report["steps"]  # the station explained each one, once
    delivery = d["delivery"]
    assert delivery["resends"] > 0 and delivery["recovered"] > 0 and delivery["unacknowledged"] == 0, delivery
    m = report["moves"]
    assert m["moves_executed_twice"] == 0 and m["unexpected_targets"] == 0, m
    for name, link in report["link_counts"].items():  # the faults were really there, on every link
        assert link["to_vehicle"]["lost"] + link["from_vehicle"]["lost"] > 0, name
    assert "gave up on" not in (out / "station.log").read_text()
