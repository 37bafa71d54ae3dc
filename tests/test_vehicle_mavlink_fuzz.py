"""The vehicle under fuzz over real UDP (a short run; bench/faults_fuzz.py sends 100 000 packets per target).

It gets a few thousand datagrams of every kind `fuzz_packets` makes (random bytes, truncated and oversized
frames, bad CRCs, every message id with wild fields, corrupt decisions), answers a control client between
batches, then flies a mission.
"""

from __future__ import annotations

import math
import socket
import time

import pytest
from pymavlink import mavwp

from autopilot.mavlink.dialect import mavlink as M
from fuzz_packets import KINDS, FuzzGenerator
from mavlink_support import MISSIONS, VehicleProcess, client, vehicle_alive, wait_msg

pytestmark = pytest.mark.slow


def upload_mission(conn, path, timeout=30.0) -> None:
    """Upload a QGC WPL file with pymavlink's loader, retrying while another upload blocks us."""
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        conn.mav.mission_count_send(1, 1, loader.count(), 0)
        while time.monotonic() < end:
            msg = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True,
                                  timeout=1.0)
            if msg is None:
                break
            if msg.get_type() == "MISSION_ACK":
                if msg.type == M.MAV_MISSION_ACCEPTED:
                    return
                break  # e.g. DENIED while the fuzzer's half-finished upload times out: try again
            wp = loader.wp(msg.seq)
            conn.mav.mission_item_int_send(1, 1, msg.seq, wp.frame, wp.command, 0, wp.autocontinue, wp.param1,
                                           wp.param2, wp.param3, wp.param4, int(wp.x * 1e7), int(wp.y * 1e7), wp.z, 0)
        time.sleep(0.5)
    raise AssertionError("mission upload did not complete")


def test_fuzzed_vehicle_still_flies_a_mission():
    gen = FuzzGenerator(seed=1234)
    veh = VehicleProcess(speedup="20")
    conn = None
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        port = veh.ports[0]
        control = client(port)
        for i, (_kind, pkt) in enumerate(gen.packets(5000)):
            sock.sendto(pkt, ("127.0.0.1", port))
            if i % 1000 == 999:  # a checkpoint: the vehicle is alive and has read what came before
                assert vehicle_alive(control), veh.output()
        assert all(gen.counts[k] > 0 for k in KINDS) and len(gen.ids) >= 250, gen.counts
        control.close()
        assert veh.proc.poll() is None, veh.output()

        conn = client(port)
        hb = wait_msg(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == 1, 10)
        assert hb is not None, veh.output()
        # whatever the fuzzer changed: a known state (streams on, disarmed on the ground). Stream rates
        # belong to the link, as ArduPilot's SRx_ rates do, so the fuzzer's REQUEST_DATA_STREAMs count
        conn.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_ALL, 10, 1)
        conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0)
        wait_msg(conn, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_COMPONENT_ARM_DISARM, 5)
        upload_mission(conn, MISSIONS / "short_land.waypoints")
        conn.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)
        assert wait_msg(conn, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE, 5).result == 0
        end = time.monotonic() + 30
        while time.monotonic() < end:
            conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = wait_msg(conn, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_COMPONENT_ARM_DISARM, 3)
            if ack is not None and ack.result == 0:
                break
            time.sleep(0.5)  # pre-arm checks may still be settling
        assert ack is not None and ack.result == 0, veh.output()
        reached = set()
        landed = False
        end = time.monotonic() + 60
        while time.monotonic() < end and not landed:
            msg = wait_msg(conn, ["MISSION_ITEM_REACHED", "HEARTBEAT"], timeout=1.0)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ITEM_REACHED":
                reached.add(msg.seq)
            elif msg.get_srcSystem() == 1 and reached and not msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED:
                landed = True
        assert {1, 2, 3} <= reached and landed, veh.output()
        pos = wait_msg(conn, "LOCAL_POSITION_NED", timeout=5)
        assert math.hypot(pos.x - 8.5, pos.y - 5.5) < 0.6 and abs(pos.z) < 0.3
    finally:
        sock.close()
        if conn is not None:
            conn.close()
        code = veh.stop()
    out = veh.output()
    assert code == 0, out
    assert "Traceback" not in out and "could not be handled" not in out, out
    assert "stopped after" in out and " 0 handler errors" in out
