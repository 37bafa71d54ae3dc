"""The pilot arms when the vehicle says it can (its pre-arm health), not by trying until it stops refusing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink import mavutil

from mavclient.errors import LinkError
from mavclient.prearm import PrearmHealth
from mavclient.vehicle_link import VehicleLink
from mavlink_support import VehicleProcess
from protocol.mavlink import mavlink

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"
SENSORS = mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_AHRS
GOOD_EKF = (mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_VELOCITY_VERT
            | mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_PRED_POS_HORIZ_ABS)


def message(msg, src=(1, 1)):
    """A decoded message as pymavlink hands it over, from system/component `src`."""
    mav = mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    return mav.decode(bytearray(msg.pack(mav)))


def sys_status(present: int, health: int):
    return message(mavlink.MAVLink_sys_status_message(present, present, health, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))


def test_the_vehicles_own_prearm_bit_decides_when_it_reports_one():
    h = PrearmHealth(1, 1)
    assert not h.reported and not h.ready()
    bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    h(sys_status(SENSORS | bit, SENSORS))  # sensors healthy, but the vehicle's own check fails
    assert h.reported and not h.ready()
    assert "SYS_STATUS pre-arm check failing" in h.failing()
    h(sys_status(SENSORS | bit, SENSORS | bit))
    assert h.ready()


def test_without_the_bit_dronekits_rule_reads_the_gps_fix_and_the_ekf_flags():
    h = PrearmHealth(1, 1)
    h(message(mavlink.MAVLink_ekf_status_report_message(GOOD_EKF | mavlink.EKF_CONST_POS_MODE, 0, 0, 0, 0, 0)))
    assert not h.ready() and any("EKF flags" in f for f in h.failing())
    h(message(mavlink.MAVLink_ekf_status_report_message(GOOD_EKF, 0, 0, 0, 0, 0)))
    h(message(mavlink.MAVLink_gps_raw_int_message(0, 2, 0, 0, 0, 0, 0, 0, 0, 5)))
    assert not h.ready() and h.failing() == ["GPS fix type 2 (3D needed)"]
    h(message(mavlink.MAVLink_gps_raw_int_message(0, 3, 0, 0, 0, 0, 0, 0, 0, 9)))
    assert h.ready()
    # another system's or component's health is not the vehicle's
    h(message(mavlink.MAVLink_gps_raw_int_message(0, 0, 0, 0, 0, 0, 0, 0, 0, 0), src=(1, 190)))
    assert h.ready()


def test_a_vehicle_that_never_becomes_armable_gets_a_clear_error_and_no_arm_command(tmp_path):
    params = tmp_path / "nogps.parm"
    params.write_text("SIM_GPS_DISABLE 1\n")  # the GPS never delivers a fix: never armable
    vehicle = VehicleProcess("--params", str(params), "--verbose")
    link = None
    try:
        link = VehicleLink(f"udpout:127.0.0.1:{vehicle.ports[0]}", wall_timeout_s=20)
        link.wait_heartbeat()
        link.set_mode("GUIDED")
        with pytest.raises(LinkError, match=r"not armable within 5 s \(simulated\): .*GPS"):
            link.arm(sim_timeout=5.0)
        assert not link.state.armed
        # the pilot asked nothing the vehicle had to refuse: no pre-arm text was provoked
        assert not [text for _, _, text in link.state.texts if "PreArm" in text]
    finally:
        if link is not None:
            link.close()
        vehicle.stop()
    assert "PreArm" not in vehicle.output()


@pytest.mark.slow
def test_a_mission_starts_without_any_critical_prearm_text(tmp_path):
    (tmp_path / "m.toml").write_text(f"""
[mission]
name = "arming"
task = "episodic"
seed = 2
model = "{MODEL}"
speedup = "max"
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[14.5, 16.5]]
[flight]
start = [10, 10]
[expect]
found_within_steps = 30
""")
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "xdrone.cli", "mission", str(tmp_path / "m.toml"), "--out", str(out), "--no-review"],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    log = mavutil.mavlink_connection(str(out / "session.tlog"))
    texts = []
    while (msg := log.recv_match(type="STATUSTEXT")) is not None:
        if msg.get_srcComponent() == 1:
            texts.append((msg.severity, msg.text))
    assert ("Arming motors" in [t for _, t in texts]), texts  # it did arm, and flew
    assert not [t for sev, t in texts if "PreArm" in t or sev <= mavlink.MAV_SEVERITY_CRITICAL], texts
