"""The pilot ends its search cleanly when the vehicle takes the flight (a failsafe, an operator), and says why."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from introspection.replay import iter_log
from learner.flight.ending import end_line, takeover_cause, takeover_sentence
from mavclient.errors import ModeTakenOver
from protocol.decision import Decision, is_decision
from protocol.statustext import Reassembler

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "non-episodic-history2" / "model.zip"
XDRONE = [sys.executable, "-m", "xdrone.cli"]


@pytest.mark.parametrize("mode, texts, cause, sentence", [
    ("RTL", ["Battery 1 is low 14.58V used 2640 mAh", "Mode RTL (battery failsafe)"], "battery failsafe",
     "the battery failsafe is bringing the vehicle home"),
    ("LAND", ["Battery 1 is critical 14.10V used 3100 mAh", "Mode LAND (battery failsafe)"], "battery failsafe",
     "the battery failsafe is landing the vehicle"),
    ("LAND", ["EKF variance", "Mode LAND (EKF failsafe)", "EKF Failsafe: changed to LAND Mode"], "EKF failsafe",
     "the EKF failsafe is landing the vehicle"),
    ("BRAKE", ["GCS Failsafe: heartbeat lost, BRAKE then LAND", "Mode BRAKE (GCS failsafe)"], "GCS failsafe",
     "the GCS failsafe has stopped the vehicle"),
    ("RTL", ["Battery 1 is low 14.58V used 2640 mAh"], "battery failsafe",  # the mode's own text lost on the way
     "the battery failsafe is bringing the vehicle home"),
    ("LOITER", ["Battery 1 is low 14.58V used 2640 mAh", "Mode LOITER"], "mode change to LOITER by the operator",
     "the operator switched the vehicle to LOITER"),  # an operator's change comes without a reason
    ("LOITER", [], "mode change to LOITER by the operator", "the operator switched the vehicle to LOITER"),
])
def test_the_cause_of_a_takeover_comes_from_the_vehicles_texts(mode, texts, cause, sentence):
    exc = ModeTakenOver({"RTL": 6, "LAND": 9, "BRAKE": 17, "LOITER": 5}[mode], mode, texts)
    assert takeover_cause(exc) == cause
    assert takeover_sentence(cause, mode) == sentence
    assert end_line(399, sentence) == f"search ended at step 399: {sentence}"


@pytest.mark.slow
def test_a_battery_failsafe_mid_search_ends_the_flight_cleanly_and_says_why(tmp_path):
    """A pack whose low-battery failsafe trips after 100 mAh: RTL mid-search, the pilot exits 0 and says so."""
    (tmp_path / "batt.parm").write_text("# a 1000 mAh monitor whose failsafe keeps 900 mAh: trips 100 mAh in\n"
                                        "BATT_CAPACITY 1000\nBATT_LOW_MAH 900\nBATT_LOW_VOLT 0\nBATT_CRT_VOLT 0\n")
    (tmp_path / "m.toml").write_text(f"""
[mission]
name = "battery"
task = "non-episodic"
seed = 3
model = "{MODEL}"
timeout_s = 200
[vehicle]
params = "batt.parm"
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[30.5, 30.5]]
[flight]
start = [20, 20]
[run]
steps = 200
""")
    out = tmp_path / "out"
    res = subprocess.run([*XDRONE, "mission", str(tmp_path / "m.toml"), "--out", str(out), "--no-review"], capture_output=True,
                         text=True, timeout=300)
    report = json.loads((out / "report.json").read_text())
    assert res.returncode == 0, res.stdout + res.stderr
    assert report["ended_by"] == "battery failsafe" and report["pilot_error"] == ""
    steps = report["steps"]
    assert 3 < steps < 200  # the failsafe came mid-search, not before the first move nor at the goal
    line = f"search ended at step {steps}: the battery failsafe is bringing the vehicle home"
    assert report["end_line"] == line
    pilot_log = (out / "pilot.log").read_text().splitlines()
    assert line in pilot_log and not any("Traceback" in x or "error" in x.lower() for x in pilot_log)
    # the station's link heard the pilot's end line (chunked, NOTICE) after the vehicle's failsafe texts
    decisions, texts, assembler = [], [], Reassembler()
    for msg in iter_log(out / "session.tlog"):
        if is_decision(msg):
            decisions.append(Decision.from_message(msg))
        elif msg.get_type() == "STATUSTEXT":
            whole = assembler.add(msg)
            if whole is not None:
                texts.append(whole)
    vehicle = [t.text for t in texts if (t.sysid, t.compid) == (1, 1)]
    assert "Mode RTL (battery failsafe)" in vehicle
    pilot = [t for t in texts if t.sysid == 253]
    assert [t.text for t in pilot] == [line] and pilot[0].severity == 5  # MAV_SEVERITY_NOTICE
    # the horizon shrank with the pack: battery-limited, falling to the last decision, and success with it
    limited = [d for d in decisions if d.battery_limited]
    assert limited and limited[-1].step == decisions[-1].step
    lefts = [d.steps_left for d in limited]
    # the pilot reads the consumed mAh from telemetry paced in wall-clock time, so one reading can lag a move
    # and the running mean per move dip: the horizon may rise by a step, never more, and falls overall
    assert all(b <= a + 1 for a, b in zip(lefts, lefts[1:])), lefts
    assert lefts[-1] <= 2 and lefts[0] > lefts[-1] + 3, lefts
    assert decisions[0].steps_left == 150 and not decisions[0].battery_limited
    assert max(limited[-1].estimates.rollout_success) < max(decisions[0].estimates.rollout_success)
    assert all(1.0 < d.seconds_per_move < 5.0 for d in decisions[1:])  # measured simulated seconds per move
    flight = json.loads((out / "flight.json").read_text())
    assert flight["mah_per_move"] > 0 and flight["ended_by"] == "battery failsafe"


@pytest.mark.slow
def test_an_operators_mode_change_ends_the_search_and_the_operator_hears_why():
    """A ground station switches the vehicle to LOITER after three moves: the pilot ends there, exit-clean."""
    from learner.dqn.model_io import load_agent
    from learner.flight.backend import FlightSettings
    from learner.flight.pilot import FlightGoal, fly
    from lockstep_support import start_held_vehicle
    from mavlink_support import client, wait_msg
    from protocol.mavlink import mavlink
    from xdrone.scenario.processes import end_process, free_udp_port

    agent = load_agent(ROOT / "mission_files" / "models" / "episodic-history")
    pilot_port, operator_port = free_udp_port(), free_udp_port()
    proc = start_held_vehicle(pilot_port, "--link", f"udpin:127.0.0.1:{operator_port}", "--mailboxes", "35.5,35.5")
    operator = client(operator_port)
    answers = []

    def switch_after_three(rec) -> None:
        if rec.step == 2:  # the third move flown (steps count from 0); the vehicle answers commands while the pilot holds its clock
            operator.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0,
                                           mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5, 0, 0, 0, 0, 0)
            answers.append(wait_msg(operator, "COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE))

    try:
        log = fly(agent.model, f"udpout:127.0.0.1:{pilot_port}", "episodic", agent.obs_mode, FlightGoal(),
                  FlightSettings(start_cell=(5, 5)), on_step=switch_after_three)
        assert answers and answers[0].result == mavlink.MAV_RESULT_ACCEPTED
        assert len(log.steps) == 3 and log.error == ""
        assert log.ended_by == "mode change to LOITER by the operator"
        line = "search ended at step 3: the operator switched the vehicle to LOITER"
        assert log.end_line == line
        heard = wait_msg(operator, "STATUSTEXT", lambda m: m.get_srcSystem() == 253, timeout=10.0)
        assert heard is not None and heard.severity == mavlink.MAV_SEVERITY_NOTICE
        assert heard.text == line[:50]  # the first chunk of the end line, routed to every ground station
    finally:
        operator.close()
        end_process(proc, 10)


@pytest.mark.slow
def test_an_ekf_failsafe_ends_the_search_and_the_cut_move_is_accounted_for(tmp_path):
    """GPS off 10 s after take-off for 40 s: the estimator gives up the position, the vehicle lands on its own."""
    (tmp_path / "m.toml").write_text(f"""
[mission]
name = "ekf"
task = "episodic"
seed = 5
model = "{ROOT / 'mission_files' / 'models' / 'episodic-history' / 'model.zip'}"
timeout_s = 200
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[35.5, 35.5]]
[flight]
start = [5, 5]
[faults]
gps_dropout = [10, 40]
""")
    out = tmp_path / "out"
    res = subprocess.run([*XDRONE, "mission", str(tmp_path / "m.toml"), "--out", str(out), "--no-review"], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr  # every check passed, the decision accounting among them
    report = json.loads((out / "report.json").read_text())
    assert report["ended_by"] == "EKF failsafe"
    assert report["end_line"] == f"search ended at step {report['steps']}: the EKF failsafe is landing the vehicle"
    # the decision sent before the landing cut its move short is in the tlog, flown never: accounted as interrupted
    d = report["decisions"]
    assert d["interrupted"] == 1 and d["accounted"] and d["not_flown_in_tlog"] == 0
