"""The faults-lossy mission (20 % loss, 100 ms +- 20 ms on every link) loses no decision: resent until acknowledged.

Each case is a real `xdrone mission` (vehicle, station and pilot processes, a fault-injecting relay per link) of
mission_files/faults-lossy.toml with the link faults of one seed; before the pilot resent its decisions, the
first seed lost 4 of 16 (the station never explained them, the tlog lacked them).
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


@pytest.mark.slow
@pytest.mark.parametrize("seed, loss", [(1, 20), (2, 20), (3, 20), (1, 30)],
                         ids=["seed1-20%", "seed2-20%", "seed3-20%", "seed1-30%"])
def test_a_lossy_mission_loses_no_decision_and_flies_no_move_twice(tmp_path, seed, loss):
    out = tmp_path / "out"
    res = subprocess.run([*XDRONE, "mission", str(lossy_mission(tmp_path, seed, loss)), "--out", str(out),
                          "--no-review"], capture_output=True, text=True, timeout=420)
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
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
