"""With its default links the vehicle reaches a ground station listening on UDP 14550, as QGroundControl does, and
the docs' recipe (station and pilot on the default pilot link) brings the explanations to it."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from protocol.mavlink import VEHICLE_SYSID, mavlink

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
XDRONE = [sys.executable, "-m", "xdrone.cli"]


def free(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def wait_for(conn, want, timeout: float, what: str):
    """The first message for which want(msg) holds, within `timeout` wall-clock seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.5)
        if msg is not None and want(msg):
            return msg
    pytest.fail(f"no {what} within {timeout:g} s")


def test_a_ground_station_on_14550_connects_and_sees_the_explanations(tmp_path):
    from pymavlink import mavutil

    from xdrone.commands.fly import DEFAULT_CONNECT
    from xdrone.commands.vehicle import DEFAULT_LINKS

    if not (free(14550) and free(14540)):
        pytest.skip("UDP 14550 or 14540 is taken on this machine (a ground station or another vehicle)")
    assert "udpout:127.0.0.1:14550" in DEFAULT_LINKS
    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:14550", source_system=255, source_component=190)
    procs = []
    try:
        procs.append(subprocess.Popen([*XDRONE, "vehicle"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        hb = wait_for(gcs, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == VEHICLE_SYSID, 90,
                      "vehicle heartbeat on 14550")
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        # both ways: the vehicle answers the ground station at the address it sent from (as QGC's param download)
        gcs.mav.param_request_list_send(VEHICLE_SYSID, 1)
        wait_for(gcs, lambda m: m.get_type() == "PARAM_VALUE", 30, "PARAM_VALUE answer")
        # docs/ground-stations.md: the station and the pilot share the vehicle's default listening link
        procs.append(subprocess.Popen([*XDRONE, "station", "--connect", DEFAULT_CONNECT, "--no-console",
                                       "--tlog", str(tmp_path / "s.tlog")],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        fly = subprocess.Popen([*XDRONE, "fly", "--model", str(ROOT / "mission_files" / "models" / "episodic-history"),
                                "--steps", "2", "--no-land"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
        procs.append(fly)
        text = wait_for(gcs, lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith("#0 "), 180,
                        "the station's explanation of step 0 on 14550")
        assert text.get_srcSystem() != VEHICLE_SYSID  # the station's own text, routed by the vehicle
        out, _ = fly.communicate(timeout=180)
        assert fly.returncode == 0, out
        assert f"waiting for a heartbeat on {DEFAULT_CONNECT}" in out
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        gcs.close()
