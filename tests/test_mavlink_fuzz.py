"""Bad input over real UDP: thousands of random and mutated packets, then the vehicle flies a mission."""

from __future__ import annotations

import math
import os
import random
import socket
import struct
import time

import pytest
from pymavlink import mavwp

from autopilot.mavlink.dialect import mavlink as M, new_codec
from test_mavlink_support import MISSIONS, VehicleProcess, client, wait_msg

pytestmark = pytest.mark.slow

SPECIAL_FLOATS = (float("nan"), float("inf"), float("-inf"), 3.4e38, -3.4e38, 0.0, 1e-45)
INT_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535), "int16_t": (-32768, 32767),
              "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1),
              "int64_t": (-2**63, 2**63 - 1)}
TARGETED = [M.MAVLink_command_long_message, M.MAVLink_command_int_message, M.MAVLink_set_mode_message,
            M.MAVLink_set_position_target_local_ned_message, M.MAVLink_set_position_target_global_int_message,
            M.MAVLink_mission_count_message, M.MAVLink_mission_item_int_message, M.MAVLink_mission_item_message,
            M.MAVLink_mission_request_int_message, M.MAVLink_mission_request_list_message,
            M.MAVLink_mission_set_current_message, M.MAVLink_param_set_message, M.MAVLink_param_request_read_message,
            M.MAVLink_request_data_stream_message, M.MAVLink_file_transfer_protocol_message,
            M.MAVLink_timesync_message, M.MAVLink_heartbeat_message, M.MAVLink_mission_ack_message]


def random_value(rng: random.Random, ftype: str):
    if ftype in ("float", "double"):
        return rng.choice(SPECIAL_FLOATS) if rng.random() < 0.3 else rng.uniform(-1e6, 1e6)
    if ftype == "char":
        return bytes(rng.randrange(256) for _ in range(rng.randrange(20)))
    lo, hi = INT_RANGES[ftype]
    return rng.choice((lo, hi, 0, 1)) if rng.random() < 0.3 else rng.randint(lo, hi)


def random_message(rng: random.Random, cls):
    """An instance of `cls` with random (often extreme) field values, addressed to the vehicle."""
    values = []
    for name, ftype, length in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths or [0] * len(cls.fieldnames)):
        if name == "target_system":
            values.append(1)
        elif name == "target_component":
            values.append(rng.choice((0, 1)))
        elif length and ftype != "char":
            values.append([random_value(rng, ftype) for _ in range(length)])
        elif ftype == "char":
            values.append(bytes(rng.randrange(32, 127) for _ in range(rng.randrange(1, length + 1 if length else 2))))
        else:
            values.append(random_value(rng, ftype))
    return cls(*values)


def fuzz_packets(rng: random.Random, n: int) -> list[bytes]:
    """Random bytes, random messages of every type, targeted messages, mutated and truncated packets."""
    enc = new_codec(250, 1)
    classes = list(M.mavlink_map.values())
    out = []
    while len(out) < n:
        kind = rng.random()
        try:
            if kind < 0.15:
                out.append(os.urandom(rng.randrange(1, 300)))
                continue
            cls = rng.choice(TARGETED) if kind < 0.55 else rng.choice(classes)
            buf = bytearray(random_message(rng, cls).pack(enc))
        except Exception:
            continue  # a value pymavlink itself cannot pack
        r = rng.random()
        if r < 0.2:
            for _ in range(rng.randrange(1, 4)):  # flipped bytes: mostly bad CRCs
                buf[rng.randrange(len(buf))] = rng.randrange(256)
        elif r < 0.3:
            buf = buf[: rng.randrange(1, len(buf))]  # truncated
        elif r < 0.35:
            buf[7:10] = struct.pack("<I", rng.randrange(20000, 2**24))[:3]  # unknown message id
        elif r < 0.4:
            buf = buf + buf  # two in one datagram
        out.append(bytes(buf))
    return out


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
    rng = random.Random(1234)
    veh = VehicleProcess(speedup="20")
    conn = None
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        port = veh.ports[0]
        packets = fuzz_packets(rng, 6000)
        for i, pkt in enumerate(packets):
            sock.sendto(pkt, ("127.0.0.1", port))
            if i % 200 == 0:
                time.sleep(0.01)  # let the vehicle read; a flood beyond the socket buffer is just dropped
        time.sleep(1.0)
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
    assert "stopped after" in out
