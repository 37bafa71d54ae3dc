"""A pilot whose vehicle goes away mid-flight keeps the steps it flew: `xdrone fly --log` writes a partial log."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from lockstep_support import start_held_vehicle
from xdrone.scenario.processes import XDRONE, end_process, free_udp_port

MODEL = Path(__file__).resolve().parents[1] / "mission_files" / "models" / "non-episodic-history" / "model.zip"


@pytest.mark.slow
def test_a_vehicle_that_stops_mid_flight_leaves_a_partial_log(tmp_path):
    port = free_udp_port()
    vehicle = start_held_vehicle(port, "--duration", "30")  # 30 simulated seconds, then it stops answering
    try:
        log = tmp_path / "flight.json"
        fly = subprocess.run([*XDRONE, "fly", "--model", str(MODEL), "--connect", f"udpout:127.0.0.1:{port}",
                              "--steps", "500", "--no-estimates", "--wall-timeout", "3", "--log", str(log)],
                             capture_output=True, text=True, timeout=180)
    finally:
        end_process(vehicle, 5)
    assert fly.returncode != 0 and "Traceback" not in fly.stderr
    assert "partial log" in fly.stderr
    doc = json.loads(log.read_text())
    assert doc["error"] and doc["error"] in fly.stderr
    assert 0 < len(doc["steps"]) < 500
    assert [s["step"] for s in doc["steps"]] == list(range(len(doc["steps"])))  # every step flown, in order, from 0
