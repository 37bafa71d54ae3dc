"""The endpoint on a real Vehicle, stepped in-process, with a pymavlink client over real UDP."""

from __future__ import annotations

import math
import struct
from collections import Counter

import pytest
from pymavlink import mavutil

from autopilot.mavlink import ftp
from protocol.statustext import Reassembler
from mavlink_support import InProcess, client

M = mavutil.mavlink


def types(msgs) -> Counter:
    return Counter(m.get_type() for m in msgs)


def test_heartbeat_and_default_streams_on_simulation_time(sim):
    msgs = sim.advance(5.0)
    c = types(msgs)
    for kind in ("HEARTBEAT", "SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE",
                 "VFR_HUD", "HOME_POSITION", "EXTENDED_SYS_STATE", "BATTERY_STATUS", "SYSTEM_TIME",
                 "MISSION_CURRENT", "DISTANCE_SENSOR"):
        assert c[kind] > 0, kind
    assert 4 <= c["HEARTBEAT"] <= 6  # 1 Hz of simulated time
    assert 45 <= c["LOCAL_POSITION_NED"] <= 55
    assert c["POSITION_TARGET_LOCAL_NED"] == 0  # only in GUIDED
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"][-1]
    assert (hb.type, hb.autopilot, hb.custom_mode) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    lp = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"][-1]
    assert abs(lp.time_boot_ms / 1000.0 - sim.vehicle.time_s) < 0.2
    ds = [m for m in msgs if m.get_type() == "DISTANCE_SENSOR"][-1]
    v = sim.vehicle
    assert ds.current_distance == round(v.range_m * 100) and ds.max_distance == round(v.range_max_m * 100)
    assert (ds.min_distance, ds.covariance, ds.orientation, ds.id) == (0, 255, 0, 0)
    assert ds.type == M.MAV_DISTANCE_SENSOR_UNKNOWN
    assert all(m.get_seq() == (msgs[0].get_seq() + i) % 256 for i, m in enumerate(msgs))  # no gaps


def test_message_interval_request_message_and_data_stream(sim):
    ack = sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 20000)  # 50 Hz
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert 95 <= types(sim.advance(2.0))["ATTITUDE"] <= 105
    assert sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1).result == 0
    assert types(sim.advance(1.0))["ATTITUDE"] <= 1
    sim.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE)
    mi = sim.wait_for("MESSAGE_INTERVAL", sim_timeout=2)
    assert mi.message_id == M.MAVLINK_MSG_ID_ATTITUDE and mi.interval_us == -1
    assert sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000).result == M.MAV_RESULT_DENIED
    # REQUEST_DATA_STREAM as MAVProxy sends it at connection
    sim.gcs.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_ALL, 2, 1)
    sim.advance(0.5)
    c = types(sim.advance(5.0))
    assert 8 <= c["ATTITUDE"] <= 12 and 8 <= c["LOCAL_POSITION_NED"] <= 12
    # REQUEST_MESSAGE and REQUEST_AUTOPILOT_CAPABILITIES
    sent = []
    assert sim.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION).result == 0
    av = sim.wait_for("AUTOPILOT_VERSION", sim_timeout=2)
    for bit in (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2, M.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT, M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT, M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT):
        assert av.capabilities & bit
    assert not av.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
    assert sim.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1).result == 0
    assert sim.wait_for("AUTOPILOT_VERSION", sim_timeout=2, sent=sent)
    assert sim.command(M.MAV_CMD_REQUEST_MESSAGE, 12345).result == M.MAV_RESULT_UNSUPPORTED
    assert sim.command(M.MAV_CMD_GET_HOME_POSITION).result == 0
    home = sim.wait_for("HOME_POSITION", sim_timeout=2)
    assert home.latitude == round(sim.vehicle.home.lat_deg * 1e7)


def test_commands_ack_refusals_and_unsupported(sim):
    ack = sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # right after boot: no GPS fix yet
    assert ack.result == M.MAV_RESULT_FAILED and ack.target_system == 255
    # the reason comes as a STATUSTEXT (the vehicle sends it before the ACK)
    assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("PreArm") for m in sim.inbox)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 42).result == M.MAV_RESULT_UNSUPPORTED
    assert sim.command(31999).result == M.MAV_RESULT_UNSUPPORTED
    assert sim.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5).result == M.MAV_RESULT_FAILED
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 7).result == M.MAV_RESULT_DENIED
    assert sim.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, float("nan")).result == M.MAV_RESULT_DENIED
    # force arm (21196) skips the pre-arm checks; SET_MODE works as DO_SET_MODE
    ack = sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    assert ack.result == 0 and sim.vehicle.armed
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == 0 and not sim.vehicle.armed
    sim.ready_to_arm()
    sim.gcs.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
    assert sim.wait_for("COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE).result == 0
    hb = sim.wait_for("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    assert hb.custom_mode == 4
    # COMMAND_INT too
    sim.gcs.mav.command_int_send(1, 1, 0, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 1, 0, 0, 0, 0, 0, 0)
    assert sim.wait_for("COMMAND_ACK", lambda m: m.command == 400).result == 0
    sim.gcs.mav.command_int_send(1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 4242, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert sim.wait_for("COMMAND_ACK", lambda m: m.command == 4242).result == M.MAV_RESULT_UNSUPPORTED
    assert sim.endpoint.stats["handler_errors"] == 0


def test_guided_targets_frames_fence_and_outside_guided(sim):
    sim.takeoff(5.0)
    v = sim.vehicle
    mask = 0x0DF8
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, 2, 1, -5, 0, 0, 0, 0, 0, 0,
                                                   0, 0)
    pt = sim.wait_for("POSITION_TARGET_LOCAL_NED", lambda m: abs(m.x - 2) < 1e-3, 2)
    assert pt and abs(pt.y - 1) < 1e-3 and pt.type_mask == 0x0DF8
    sim.advance(6.0)
    n, e, d = v.true_position_ned()
    assert math.hypot(n - 2, e - 1) < 0.15
    # offset from the current position
    before = v.position_target
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_OFFSET_NED, mask, 1, 0, 0, 0, 0, 0,
                                                   0, 0, 0, 0, 0)
    sim.advance(0.2)
    assert v.position_target[0] == pytest.approx(v.position_ned[0] + 1, abs=0.1) or \
        v.position_target[0] == pytest.approx(before[0] + 1, abs=0.15)
    # fence refusal: target kept, WARNING starting "Fence: ", long text chunked and reassembled
    target = v.position_target
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, -3, 1, -5, 0, 0, 0, 0, 0, 0,
                                                   0, 0)
    asm = Reassembler()
    got = sim.advance(0.5)
    texts = [t.text for t in (asm.add(m) for m in got if m.get_type() == "STATUSTEXT") if t]
    fence = [t for t in texts if t.startswith("Fence: ")]
    assert fence and len(fence[0]) > 50
    chunks = [m for m in got if m.get_type() == "STATUSTEXT" and m.id != 0]
    assert chunks and chunks[0].severity == M.MAV_SEVERITY_WARNING and chunks[0].chunk_seq == 0
    assert v.position_target[:3] == target[:3]
    # global target
    lat, lon, _ = v.geo.to_lla(3.0, 2.0, 0.0)
    sim.gcs.mav.set_position_target_global_int_send(0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask,
                                                    int(lat * 1e7), int(lon * 1e7), 6.0, 0, 0, 0, 0, 0, 0, 0, 0)
    sim.advance(0.2)
    assert v.position_target[:3] == pytest.approx((3.0, 2.0, -6.0), abs=0.02)
    # NaN target: refused, nothing changes, no crash
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, float("nan"), 0, -5, 0, 0,
                                                   0, 0, 0, 0, 0, 0)
    sim.advance(0.2)
    assert v.position_target[:3] == pytest.approx((3.0, 2.0, -6.0), abs=0.02)
    # outside GUIDED the target is ignored (with a note)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 5).result == 0
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, 10, 10, -5, 0, 0, 0, 0, 0,
                                                   0, 0, 0)
    note = sim.wait_for("STATUSTEXT", lambda m: "not GUIDED" in m.text, 1)
    assert note is not None and v.mode == 5
    assert sim.endpoint.stats["handler_errors"] == 0


def upload(sim, items):
    """Upload (frame, cmd, lat, lon, alt) items through the mission protocol; returns the MISSION_ACK."""
    sim.gcs.mav.mission_count_send(1, 1, len(items), 0)
    for _ in range(len(items)):
        req = sim.wait_for("MISSION_REQUEST", sim_timeout=3)
        assert req is not None
        frame, cmd, lat, lon, alt = items[req.seq]
        sim.gcs.mav.mission_item_int_send(1, 1, req.seq, frame, cmd, 0, 1, 0, 0, 0, 0, int(lat * 1e7),
                                          int(lon * 1e7), alt, 0)
    return sim.wait_for("MISSION_ACK", sim_timeout=3)


def test_mission_upload_download_and_auto(sim):
    v = sim.vehicle
    ll = lambda n, e: v.geo.to_lla(n, e, 0.0)[:2]  # noqa: E731
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [(0, 16, v.home.lat_deg, v.home.lon_deg, 0), (rel, 22, 0, 0, 4), (rel, 16, *ll(4, 0), 4),
             (rel, 16, *ll(4, 3), 4), (rel, 21, *ll(4, 3), 0)]
    ack = upload(sim, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED and v.mission_count == 5
    # download with the INT and the deprecated float requests
    sim.gcs.mav.mission_request_list_send(1, 1, 0)
    assert sim.wait_for("MISSION_COUNT", sim_timeout=2).count == 5
    sim.gcs.mav.mission_request_int_send(1, 1, 2, 0)
    it = sim.wait_for("MISSION_ITEM_INT", sim_timeout=2)
    assert it.seq == 2 and it.command == 16 and abs(it.x - round(ll(4, 0)[0] * 1e7)) <= 1
    sim.gcs.mav.mission_request_send(1, 1, 3)
    it = sim.wait_for("MISSION_ITEM", sim_timeout=2)
    assert it.seq == 3 and it.y == pytest.approx(ll(4, 3)[1], abs=1e-6)
    sim.gcs.mav.mission_ack_send(1, 1, 0, 0)
    # fly it in AUTO from the ground
    sim.ready_to_arm()
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, 3).result == 0
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    seen = []
    end = v.time_s + 90
    while v.time_s < end and (v.armed or not seen):
        seen += sim.advance(0.5)
    reached = [m.seq for m in seen if m.get_type() == "MISSION_ITEM_REACHED"]
    currents = {m.seq for m in seen if m.get_type() == "MISSION_CURRENT"}
    assert reached[:3] == [1, 2, 3] and {1, 2, 3, 4} <= currents
    assert not v.armed and v.landed
    n, e, _ = v.true_position_ned()
    assert math.hypot(n - 4, e - 3) < 0.5
    # clear
    sim.gcs.mav.mission_clear_all_send(1, 1, 0)
    assert sim.wait_for("MISSION_ACK", sim_timeout=2).type == 0 and v.mission_count == 0


def test_mission_refused_and_deprecated_upload(sim):
    v = sim.vehicle
    outside = v.geo.to_lla(-30.0, 5.0, 0.0)[:2]
    items = [(0, 16, 0, 0, 0), (3, 16, *outside, 5)]
    ack = upload(sim, items)
    assert ack.type != M.MAV_MISSION_ACCEPTED and v.mission_count == 0
    # deprecated MISSION_ITEM answers are accepted
    sim.gcs.mav.mission_count_send(1, 1, 2, 0)
    for seq in range(2):
        req = sim.wait_for("MISSION_REQUEST", sim_timeout=3)
        lat, lon = v.geo.to_lla(2.0 * seq, 1.0, 0.0)[:2]
        sim.gcs.mav.mission_item_send(1, 1, req.seq, 3, 16, 0, 1, 0, 0, 0, 0, lat, lon, 5.0, 0)
    assert sim.wait_for("MISSION_ACK", sim_timeout=3).type == M.MAV_MISSION_ACCEPTED
    assert v.mission_count == 2


def test_params_list_read_set(sim):
    v = sim.vehicle
    sim.gcs.mav.param_request_list_send(1, 1)
    got = [m for m in sim.advance(2.0) if m.get_type() == "PARAM_VALUE"]
    assert [m.param_id for m in got] == v.params.names()
    assert {m.param_count for m in got} == {len(v.params)}
    sim.skip()
    sim.gcs.mav.param_request_read_send(1, 1, b"WPNAV_SPEED", -1)
    pv = sim.wait_for("PARAM_VALUE", sim_timeout=2)
    assert pv.param_id == "WPNAV_SPEED" and pv.param_value == v.params.get("WPNAV_SPEED")
    sim.gcs.mav.param_request_read_send(1, 1, b"", 3)
    assert sim.wait_for("PARAM_VALUE", sim_timeout=2).param_index == 3
    sim.gcs.mav.param_set_send(1, 1, b"FENCE_ALT_MAX", 25.0, M.MAV_PARAM_TYPE_REAL32)
    pv = sim.wait_for("PARAM_VALUE", lambda m: m.param_id == "FENCE_ALT_MAX", 2)
    assert pv.param_value == 25.0 and v.params.get("FENCE_ALT_MAX") == 25.0 and v.fence.config.alt_max == 25.0
    sent = []
    sim.gcs.mav.param_set_send(1, 1, b"FENCE_ALT_MAX", 99999.0, M.MAV_PARAM_TYPE_REAL32)
    pv = sim.wait_for("PARAM_VALUE", lambda m: m.param_id == "FENCE_ALT_MAX", 2, sent=sent)
    assert pv.param_value == 25.0
    assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("Param:") for m in sent + sim.advance(0.2))


def test_ftp_gets_an_immediate_nak(sim):
    payload = struct.pack("<HBBBBBBI", 1, 0, ftp.OP_OPEN_FILE_RO, 16, 0, 0, 0, 0) + b"@PARAM/param.pck"
    sim.gcs.mav.file_transfer_protocol_send(0, 1, 1, list(payload.ljust(251, b"\0")))
    rep = sim.wait_for("FILE_TRANSFER_PROTOCOL", sim_timeout=0.5)
    body = bytes(rep.payload)
    assert body[3] == ftp.OP_NAK and body[5] == ftp.OP_OPEN_FILE_RO


def test_routing_between_two_links_with_the_vehicle():
    sim = InProcess(links=2)
    try:
        pilot = sim.gcs
        station = client(sim.ports[1], 252, 190)
        sim.clients.append(station)
        sim.advance(0.5)
        pilot.mav.debug_float_array_send(sim.vehicle.time_us, b"xrl", 7, [1.0] * 58)
        station.mav.statustext_send(6, b"Left 97% > right 88%")
        sim.advance(0.3)
        at_station = sim.drain(station)
        assert any(m.get_type() == "DEBUG_FLOAT_ARRAY" and m.array_id == 7 for m in at_station)
        assert any(m.get_type() == "STATUSTEXT" and m.get_srcSystem() == 252 for m in sim.inbox)
        assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 for m in at_station)
    finally:
        sim.close()


def test_gcs_heartbeat_feeds_the_failsafe(sim):
    assert sim.vehicle.failsafe.last_heartbeat is not None
    # a heartbeat from a non-GCS source (another vehicle) does not count
    sim.vehicle.failsafe.last_heartbeat = None
    sim.gcs.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0)
    sim.vehicle.run_for(0.02)
    sim.endpoint.service()
    assert sim.vehicle.failsafe.last_heartbeat is None


def test_guided_mission_item_current_2(sim):
    """ArduPilot's "guided mode waypoint": MISSION_ITEM(_INT) with current=2 sets the GUIDED target."""
    sim.takeoff(4.0)
    v = sim.vehicle
    lat, lon, _ = v.geo.to_lla(4.0, 3.0, 0.0)
    sim.gcs.mav.mission_item_int_send(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, 2, 0, 0, 0, 0, 0,
                                      int(lat * 1e7), int(lon * 1e7), 6.0, 0)
    ack = sim.wait_for("MISSION_ACK", sim_timeout=1)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    sim.advance(0.1)  # the mode writes the setpoint at its next control step
    assert v.position_target[:3] == pytest.approx((4.0, 3.0, -6.0), abs=0.02)
    assert v.mission_count == 0  # not an upload


def test_body_frames_and_yaw(sim):
    sim.takeoff(5.0)
    v = sim.vehicle
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DF8, 3, 3, -5, 0, 0, 0, 0, 0, 0,
                                                   0, 0)
    sim.advance(6.0)
    yaw = v.attitude[2]
    n0, e0, d0 = v.position_ned
    # BODY_NED: 1 m forward along the heading (north at boot), 0.5 m right
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_BODY_NED, 0x0DF8, 1, 0.5, 0, 0, 0, 0, 0, 0,
                                                   0, 0, 0)
    sim.advance(0.2)
    c, s = math.cos(yaw), math.sin(yaw)
    expect = (n0 + c - 0.5 * s, e0 + s + 0.5 * c, d0)
    assert v.position_target[:3] == pytest.approx(expect, abs=0.05)
    # BODY_OFFSET_NED with yaw (mask 0x09F8: position and yaw)
    sim.advance(4.0)
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_BODY_OFFSET_NED, 0x09F8, 0, 0, 0, 0, 0, 0, 0,
                                                   0, 0, 0.5, 0)
    sim.advance(3.0)
    assert abs(v.attitude[2] - (yaw + 0.5)) < 0.1
    # an unsupported frame and a velocity-only mask are ignored with a reason
    sim.skip()
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_GLOBAL, 0x0DF8, 1, 1, 1, 0, 0, 0, 0, 0, 0,
                                                   0, 0)
    assert sim.wait_for("STATUSTEXT", lambda m: "frame" in m.text, 1)
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, 1, 0, 0, 0, 0, 0,
                                                   0, 0)
    assert sim.wait_for("STATUSTEXT", lambda m: "only position" in m.text, 1)


def test_stream_rates_are_per_link():
    sim = InProcess(links=2)
    try:
        other = client(sim.ports[1], 254, 190)
        sim.clients.append(other)
        sim.advance(0.5)
        sim.gcs.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_ALL, 1, 1)  # MAVProxy-like, on link 0
        sim.advance(0.5)
        sim.drain(other)
        got0 = types(sim.advance(4.0))
        got1 = types(sim.drain(other))
        assert got0["LOCAL_POSITION_NED"] <= 5 and got1["LOCAL_POSITION_NED"] >= 35
    finally:
        sim.close()


def test_accepted_target_is_echoed_at_once(sim):
    sim.takeoff(4.0)
    sim.skip()
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DF8, 1.5, 0.5, -4, 0, 0, 0, 0,
                                                   0, 0, 0, 0)
    # the regular stream is 4 Hz (0.25 s); the echo comes within a control step or two
    echo = sim.wait_for("POSITION_TARGET_LOCAL_NED", lambda m: abs(m.x - 1.5) < 1e-3,
                        sim_timeout=2 * sim.vehicle.ctrl_dt)
    assert echo is not None and abs(echo.y - 0.5) < 1e-3
