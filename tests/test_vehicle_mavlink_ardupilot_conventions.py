"""The ArduCopter conventions DroneKit-Python and pymavlink's mavutil helpers rely on.

In process (a Vehicle and its Endpoint stepped by the test, a pymavlink client on real UDP):
EKF_STATUS_REPORT follows the estimator and its PRED_POS_HORIZ_ABS flag (DroneKit's is_armable)
is set exactly when arming would pass; home is mission item 0 even with no mission; uploads ask
with MISSION_REQUEST; AUTOPILOT_VERSION reads as ArduCopter 4.5.7. Against the real process:
mavutil's set_mode, arducopter_arm, motors_armed_wait and a mavwp upload loop.
"""

from __future__ import annotations

import threading

import pytest
from pymavlink import mavutil, mavwp

from mavlink_support import VehicleProcess, client, wait_msg

M = mavutil.mavlink


def test_ekf_status_report_follows_estimator_and_prearm(sim):
    v = sim.vehicle
    first = sim.wait_for("EKF_STATUS_REPORT", sim_timeout=2)
    assert first.flags & M.EKF_ATTITUDE and first.flags & M.EKF_CONST_POS_MODE  # no GPS yet
    assert not first.flags & M.EKF_PRED_POS_HORIZ_ABS
    # every report until well after settling: the flag DroneKit's is_armable reads == arming would pass
    seen = 0
    while v.time_s < 8.0:
        msg = sim.wait_for("EKF_STATUS_REPORT", sim_timeout=2)
        assert bool(msg.flags & M.EKF_PRED_POS_HORIZ_ABS) == (not v.prearm_failures()), (v.time_s, msg.flags)
        seen += bool(msg.flags & M.EKF_PRED_POS_HORIZ_ABS)
    assert seen and msg.flags & M.EKF_POS_HORIZ_ABS and not msg.flags & M.EKF_CONST_POS_MODE
    assert msg.pos_horiz_variance < 1.0 and msg.velocity_variance < 1.0
    # a failing pre-arm check that is not the estimator's clears it too (and arming is refused)
    v.battery.consumed_mah = 0.95 * v.battery.capacity_mah  # 5 % left
    msg = sim.wait_for("EKF_STATUS_REPORT", sim_timeout=2)
    assert msg.flags & M.EKF_POS_HORIZ_ABS and not msg.flags & M.EKF_PRED_POS_HORIZ_ABS
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result != M.MAV_RESULT_ACCEPTED


def test_home_is_item_zero_without_a_mission(sim):
    v = sim.vehicle
    sim.gcs.mav.mission_request_list_send(1, 1, 0)
    assert sim.wait_for("MISSION_COUNT", sim_timeout=2).count == 1
    sim.gcs.mav.mission_request_send(1, 1, 0)  # what mavutil's waypoint_request_send sends
    home = sim.wait_for("MISSION_ITEM", sim_timeout=2)
    assert home.seq == 0 and home.frame == M.MAV_FRAME_GLOBAL and home.command == M.MAV_CMD_NAV_WAYPOINT
    assert home.x == pytest.approx(v.home.lat_deg, abs=1e-5) and home.z == pytest.approx(v.home.alt_msl_m)
    cur = sim.wait_for("MISSION_CURRENT", sim_timeout=2)
    assert (cur.seq, cur.total, cur.mission_state) == (0, 0, M.MISSION_STATE_NO_MISSION)


def test_upload_asks_with_mission_request_and_numbers_from_home(sim):
    """A mavwp upload loop as ArduPilot's wiki writes it: answer MISSION_REQUEST with loader.wp(seq)."""
    v = sim.vehicle
    loader = mavwp.MAVWPLoader()
    loader.add(M.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, v.home.lat_deg, v.home.lon_deg, 0))
    for seq, (n, e) in enumerate([(0, 0), (4, 0), (4, 3)], 1):
        lat, lon, _ = v.geo.to_lla(n, e, 0.0)
        cmd = M.MAV_CMD_NAV_TAKEOFF if seq == 1 else M.MAV_CMD_NAV_WAYPOINT
        loader.add(M.MAVLink_mission_item_message(1, 1, seq, 3, cmd, 0, 1, 0, 0, 0, 0, lat if seq > 1 else 0,
                                                  lon if seq > 1 else 0, 4.0))
    sim.gcs.waypoint_clear_all_send()
    sim.gcs.waypoint_count_send(loader.count())
    for _ in range(loader.count()):
        req = sim.wait_for("MISSION_REQUEST", sim_timeout=3)
        assert req is not None
        sim.gcs.mav.send(loader.wp(req.seq))
    assert sim.wait_for("MISSION_ACK", lambda m: m.type == M.MAV_MISSION_ACCEPTED, 3) is not None
    cur = sim.wait_for("MISSION_CURRENT", sim_timeout=2)
    assert (cur.seq, cur.total) == (1, 3)  # AUTO starts at item 1; home is not counted in total
    sim.gcs.mav.mission_request_list_send(1, 1, 0)
    assert sim.wait_for("MISSION_COUNT", sim_timeout=2).count == 4


def test_autopilot_version_as_arducopter(sim):
    sim.gcs.mav.param_request_list_send(1, 1)
    msgs = []
    sim.wait_for("PARAM_VALUE", sim_timeout=2, sent=msgs)
    kinds = [m.get_type() for m in msgs]
    assert "AUTOPILOT_VERSION" in kinds  # before the first parameter: DroneKit's connect() may return soon
    assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("ArduCopter V4.5.7") for m in msgs)
    ack = sim.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    ver = sim.wait_for("AUTOPILOT_VERSION", sim_timeout=1)
    raw = ver.flight_sw_version
    assert (raw >> 24, raw >> 16 & 0xFF, raw >> 8 & 0xFF, raw & 0xFF) == (4, 5, 7, M.FIRMWARE_VERSION_TYPE_OFFICIAL)
    for bit in (M.MAV_PROTOCOL_CAPABILITY_MISSION_INT, M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED, M.MAV_PROTOCOL_CAPABILITY_MAVLINK2):
        assert ver.capabilities & bit
    assert not ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
    sim.gcs.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                  0, 0, 0, 0, 0, 0)
    assert sim.wait_for("AUTOPILOT_VERSION", sim_timeout=1) is not None


def bounded(fn, timeout: float) -> bool:
    """Run a blocking mavutil helper in a thread; True if it returned within `timeout` s."""
    t = threading.Thread(target=fn, daemon=True)
    t.start()
    t.join(timeout)
    return not t.is_alive()


@pytest.mark.slow
def test_mavutil_helpers_against_the_process():
    veh = VehicleProcess(speedup="2")
    conn = None
    try:
        conn = client(veh.ports[0])
        assert conn.wait_heartbeat(timeout=10) is not None
        assert conn.flightmode == "STABILIZE" and conn.mode_mapping()["GUIDED"] == 4
        ekf = wait_msg(conn, "EKF_STATUS_REPORT", lambda m: m.flags & M.EKF_PRED_POS_HORIZ_ABS, 20)
        assert ekf is not None, "never ready to arm"
        conn.set_mode("GUIDED")
        assert wait_msg(conn, "HEARTBEAT", lambda m: m.custom_mode == 4, 10) is not None
        conn.arducopter_arm()
        assert bounded(conn.motors_armed_wait, 10) and conn.motors_armed()
        conn.arducopter_disarm()
        assert bounded(conn.motors_disarmed_wait, 10) and not conn.motors_armed()
    finally:
        if conn is not None:
            conn.close()
        code = veh.stop()
    assert code == 0, veh.output()
