"""Real ground stations beside ours while the agent flies: MAVProxy prints the explanations and
MAVSDK-Python 4.x's telemetry status_text receives them (full stack: vehicle, station, pilot)."""

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from introspection.replay import replay_log
from station_support import MAVSDK_CLIENT  # one MAVSDK client script for both client tests
from xdrone.scenario.processes import end_process, free_udp_ports

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")

def reader(proc, sink: list[str]) -> threading.Thread:
    t = threading.Thread(target=lambda: sink.extend(proc.stdout), daemon=True)
    t.start()
    return t


def stop(proc: subprocess.Popen) -> None:
    end_process(proc, 15, (signal.SIGTERM, signal.SIGKILL))


def test_mavproxy_and_mavsdk_show_the_explanations_while_the_agent_flies(tmp_path):
    mp_port, sdk_port = free_udp_ports(2)
    (tmp_path / "m.toml").write_text(f"""
[mission]
name = "clients"
task = "episodic"
seed = 2
model = "{MODEL}"
# MAVProxy is a Python program reading every telemetry message: at --speedup max its UDP socket
# overflows and texts are lost, as they would be on a saturated radio link. 10x is what a user
# watching along would run.
speedup = 10
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[14.5, 16.5]]
[flight]
start = [10, 10]
[expect]
found_within_steps = 30
""")
    script = tmp_path / "sdk.py"
    script.write_text(MAVSDK_CLIENT)
    mp_out: list[str] = []
    sdk_out: list[str] = []
    # MAVProxy shows texts of its target component only; component 0 = every component of
    # system 1, the autopilot's and the ground station's (which runs as 1/190 in missions).
    mavproxy = subprocess.Popen([sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{mp_port}",
                                 "--target-system=1", "--target-component=0", "--non-interactive", f"--state-basedir={tmp_path}", f"--logfile={tmp_path / 'mp.tlog'}"],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sdk = subprocess.Popen([sys.executable, str(script), str(sdk_port), "150"], stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, text=True)
    threads = [reader(mavproxy, mp_out), reader(sdk, sdk_out)]
    mission = None
    try:
        # MAVSDK starts its own server first: a mission started before it listens can fly (at 10x, in seconds)
        # before MAVSDK subscribes to the texts, on a loaded machine (seen with two tests sharing one core).
        deadline = time.monotonic() + 60
        while "LISTENING\n" not in sdk_out and sdk.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "LISTENING\n" in sdk_out, "MAVSDK did not start listening"
        mission = subprocess.run([sys.executable, "-m", "xdrone.cli", "mission", str(tmp_path / "m.toml"),
                                  "--out", str(tmp_path / "out"), "--no-review", "--link", f"udpout:127.0.0.1:{mp_port}",
                                  "--link", f"udpout:127.0.0.1:{sdk_port}"],
                                 capture_output=True, text=True, timeout=240)
        # the clients may still be working through what they received
        shorts = [e.short for e in replay_log(tmp_path / "out" / "session.tlog").explanations]
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (
                all(s in "".join(mp_out) for s in shorts) and all(f"TEXT {s}\n" in sdk_out for s in shorts)):
            time.sleep(0.2)
    finally:
        stop(mavproxy)
        stop(sdk)
        for t in threads:
            t.join(timeout=10)
    assert mission.returncode == 0, mission.stdout + mission.stderr
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["finds"] == 1 and len(shorts) == report["steps"] >= 5
    printed = "".join(mp_out)
    missing = [s for s in shorts if s not in printed]
    assert not missing, f"MAVProxy did not print {missing[:3]}; its output ends with:\n{printed[-2000:]}"
    assert "READY\n" in sdk_out, "MAVSDK did not find the vehicle"
    missing = [s for s in shorts if f"TEXT {s}\n" not in sdk_out]
    assert not missing, f"MAVSDK's status_text did not deliver {missing[:3]}"
