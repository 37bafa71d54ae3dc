"""Ask why on an extra link of a real mission: MAVProxy's `long` command and a pymavlink script both get the
station's counterfactual (STATUSTEXT) and its COMMAND_ACK, the same answer `xdrone why` gives from the log."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from introspection.questions import ASK_WHY_COMMAND
from protocol.actions import ACTIONS
from protocol.mavlink import connect, mavlink
from protocol.statustext import Reassembler
from xdrone.scenario.processes import end_process, free_udp_ports

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
STATION = (252, 190)
"""The mission's station as a ground system of its own ([station] sysid = 252; see docs/ask-why.md for 1/190)."""


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"no {what} within {timeout} s")
        time.sleep(0.05)


def ask_pymavlink(gcs, station: tuple[int, int], step: int, move: int, timeout: float = 60.0):
    """Ask as a pymavlink script on a udpin link; return (the COMMAND_ACKs to us, the station's whole texts)."""
    # a udpin socket answers whoever it heard, so first hear the vehicle; a heartbeat lets the vehicle
    # route the station's answer to us; the question is asked again while unanswered
    assert gcs.wait_heartbeat(timeout=30) is not None
    # what queued while nobody read (a full socket buffer drops the newest datagrams: chunks of the answer)
    for _ in range(100_000):
        if gcs.recv_match(blocking=False) is None:
            break
    texts, acks, whole = Reassembler(), [], []
    deadline, resend = time.monotonic() + timeout, 0.0

    def answered() -> bool:
        # the ACK may overtake the text's last chunks in the vehicle's queues: wait for both
        return bool(acks) and any(t.startswith(f"Step {step}, why not") or t.startswith("why: ") for t in whole)

    while not answered() and time.monotonic() < deadline:
        if not acks and time.monotonic() >= resend:
            resend = time.monotonic() + 3.0
            gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4)
            gcs.mav.command_long_send(*station, ASK_WHY_COMMAND, 0, step, move, 0, 0, 0, 0, 0)
        msg = gcs.recv_match(blocking=True, timeout=0.5)
        if msg is None or (msg.get_srcSystem(), msg.get_srcComponent()) != (station[0] or 1, station[1]):
            continue
        if msg.get_type() == "STATUSTEXT" and (text := texts.add(msg)) is not None:
            whole.append(text.text)
        if msg.get_type() == "COMMAND_ACK" and msg.command == ASK_WHY_COMMAND and msg.target_system == 250:
            acks.append(msg)
    return acks, whole


def test_mavproxy_long_and_pymavlink_ask_why_during_a_mission(tmp_path):
    mp_port, py_port = free_udp_ports(2)
    (tmp_path / "m.toml").write_text(f"""
[mission]
name = "ask-why"
task = "episodic"
seed = 2
model = "{MODEL}"
speedup = 2
[station]
sysid = {STATION[0]}
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[35.5, 35.5]]
[flight]
start = [5, 5]
[run]
step_budget = 60
""")
    out = tmp_path / "out"
    mp_out: list[str] = []
    mavproxy = subprocess.Popen([sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{mp_port}",
                                 f"--target-system={STATION[0]}", f"--target-component={STATION[1]}", "--no-state",
                                 "--default-modules=cmdlong,link", f"--state-basedir={tmp_path}"],
                                cwd=tmp_path, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, bufsize=1)
    threading.Thread(target=lambda: mp_out.extend(mavproxy.stdout), daemon=True).start()
    gcs = connect(f"udpin:127.0.0.1:{py_port}", 250, 1)  # a pymavlink script as ground station 250
    mission = None
    try:
        mission = subprocess.Popen([sys.executable, "-m", "xdrone.cli", "mission", str(tmp_path / "m.toml"),
                                    "--out", str(out), "--no-review", "--link", f"udpout:127.0.0.1:{mp_port}",
                                    "--link", f"udpout:127.0.0.1:{py_port}"], cwd=ROOT,
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        printed = lambda: "".join(mp_out)  # noqa: E731
        wait_for(lambda: re.search(r"Step 3: I moved (\w+)", printed()), 180, "explanation of step 3 in MAVProxy")
        moved = ACTIONS.index(re.search(r"Step 2: I moved (\w+)", printed()).group(1))
        other = (moved + 1) % len(ACTIONS)
        for line in (f"long USER_2 2 {other}", f"long USER_2 2 {moved}", "long USER_2 999 0"):
            mavproxy.stdin.write(line + "\n")
            mavproxy.stdin.flush()
        wait_for(lambda: printed().count("Got COMMAND_ACK: USER_2:") >= 3, 60, "three answers in MAVProxy")

        acks, whole = ask_pymavlink(gcs, STATION, 2, other)
        assert acks and acks[0].result == mavlink.MAV_RESULT_ACCEPTED
    finally:
        if mission is not None:
            end_process(mission, 20)
        gcs.close()
        try:
            mavproxy.stdin.close()
        except OSError:
            pass
        end_process(mavproxy, 15)
    text = printed()
    answer = f"Step 2, why not {ACTIONS[other]}? "
    assert re.search(rf"{re.escape(answer)}.+\nGot COMMAND_ACK: USER_2: ACCEPTED", text), text[-3000:]
    assert f"why: at step 2 I did move {ACTIONS[moved]}\nGot COMMAND_ACK: USER_2: DENIED" in text
    assert "why: no decision at step 999 in this session\nGot COMMAND_ACK: USER_2: DENIED" in text
    # the same counterfactual `xdrone why` gives from the mission's log
    why = subprocess.run([sys.executable, "-m", "xdrone.cli", "why", "--log", str(out / "session.tlog"),
                          "--step", "2", "--instead", ACTIONS[other]], cwd=ROOT, capture_output=True, text=True,
                         timeout=60)
    assert why.returncode == 0, why.stderr
    assert f"AP: {why.stdout.strip()}\n" in text
    assert whole and set(t for t in whole if t.startswith(answer)) == {why.stdout.strip()}


def test_a_command_to_the_vehicles_system_reaches_a_missions_default_station(tmp_path):
    """QGroundControl and MAVProxy address the active vehicle's system: 1/190 reaches the station through the vehicle."""
    port = free_udp_ports(1)[0]
    (tmp_path / "m.toml").write_text(f"""
[mission]
name = "ask-why-default"
task = "episodic"
seed = 2
model = "{MODEL}"
speedup = 2
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[35.5, 35.5]]
[flight]
start = [5, 5]
[run]
step_budget = 60
""")
    gcs = connect(f"udpin:127.0.0.1:{port}", 250, 1)
    mission = subprocess.Popen([sys.executable, "-m", "xdrone.cli", "mission", str(tmp_path / "m.toml"),
                                "--out", str(tmp_path / "out"), "--no-review", "--link", f"udpout:127.0.0.1:{port}"], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # the default station is component 190 of the vehicle's system 1: address it as QGroundControl and
        # MAVProxy do (system 1, component 190); the vehicle forwards it to the station, as ArduPilot does
        texts, moved, deadline = Reassembler(), None, time.monotonic() + 180
        while moved is None and time.monotonic() < deadline:
            msg = gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
            if msg is not None and (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 190):
                whole = texts.add(msg)
                found = re.match(r"Step 1: I moved (\w+)", whole.text) if whole is not None else None
                moved = found.group(1) if found else None
        assert moved is not None, "no explanation of step 1 reached the extra link"
        other = (ACTIONS.index(moved) + 1) % len(ACTIONS)
        acks, whole = ask_pymavlink(gcs, (1, 190), 1, other)
    finally:
        end_process(mission, 20)
        gcs.close()
    assert acks and acks[0].result == mavlink.MAV_RESULT_ACCEPTED
    assert [t for t in whole if t.startswith(f"Step 1, why not {ACTIONS[other]}? ")], whole
