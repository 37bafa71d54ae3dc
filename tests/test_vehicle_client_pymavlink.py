"""A pymavlink script flies ten 1 m guided moves through `xdrone vehicle`, each checked against 0.1 m."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from mavlink_support import VehicleProcess, client, wait_msg

pytestmark = pytest.mark.slow
M = mavutil.mavlink
TOLERANCE_M = 0.1
SETTLE_S = 0.5
"""Simulated seconds the position must stay within the tolerance to count as arrived."""
MOVE_TIMEOUT_S = 10.0
"""Simulated seconds a move may take."""
MOVES = [(1, 0), (0, 1), (1, 0), (0, 1), (-1, 0), (0, -1), (1, 0), (1, 0), (0, 1), (-1, 0)]  # (dn, de)


def command(conn, cmd, *params, timeout=5.0):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    return wait_msg(conn, "COMMAND_ACK", lambda m: m.command == cmd, timeout)


def fly_to(conn, n, e, d):
    """Send a LOCAL_NED position target; return (settle time, overshoot, final error) in simulated time."""
    while conn.recv_match(blocking=False) is not None:
        pass  # skip what queued up: the move starts from the current position and time
    start_pos = wait_msg(conn, "LOCAL_POSITION_NED", timeout=5)
    conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DF8, n, e, d,
                                                0, 0, 0, 0, 0, 0, 0, 0)
    t0 = start_pos.time_boot_ms / 1000.0
    axis = (n - start_pos.x, e - start_pos.y)
    length = math.hypot(*axis) or 1.0
    inside_since = None
    overshoot = 0.0
    end = time.monotonic() + 60
    while time.monotonic() < end:
        pos = wait_msg(conn, "LOCAL_POSITION_NED", timeout=5)
        t = pos.time_boot_ms / 1000.0
        err = math.hypot(pos.x - n, pos.y - e)
        # overshoot: how far past the target along the direction of the move
        along = ((pos.x - start_pos.x) * axis[0] + (pos.y - start_pos.y) * axis[1]) / length
        overshoot = max(overshoot, along - length)
        if err <= TOLERANCE_M and abs(pos.z - d) <= 0.3:
            inside_since = t if inside_since is None else inside_since
            if t - inside_since >= SETTLE_S:
                return inside_since - t0, overshoot, err
        else:
            inside_since = None
        if t - t0 > MOVE_TIMEOUT_S:
            break
    raise AssertionError(f"move to ({n}, {e}) did not settle within {TOLERANCE_M} m in {t - t0:.1f} s "
                         f"(last error {err:.3f} m)")


def test_ten_guided_moves_within_tolerance():
    veh = VehicleProcess(speedup="20")
    conn = None
    try:
        conn = client(veh.ports[0])
        assert wait_msg(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == 1, 10)
        # a pilot asks for the position it needs, in simulated time
        assert command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50000).result == 0
        assert command(conn, M.MAV_CMD_DO_SET_MODE, 1, 4).result == 0
        end = time.monotonic() + 30
        while True:  # the pre-arm checks pass once GPS and the estimator have settled
            ack = command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if ack.result == 0 or time.monotonic() > end:
                break
            time.sleep(0.2)
        assert ack.result == 0
        assert command(conn, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5).result == 0
        assert wait_msg(conn, "LOCAL_POSITION_NED", lambda m: m.z < -4.9, 30)
        n, e = 0.5, 0.5  # the centre of the first cell
        fly_to(conn, n, e, -5)
        results = []
        for dn, de in MOVES:
            n, e = n + dn, e + de
            results.append(fly_to(conn, n, e, -5))
        for settle, overshoot, err in results:
            assert err <= TOLERANCE_M and overshoot <= 0.1
        print("settle times (s):", [round(r[0], 2) for r in results],
              "overshoot (m):", [round(r[1], 3) for r in results])
        assert command(conn, M.MAV_CMD_NAV_LAND).result == 0
        assert wait_msg(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == 1
                        and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 60)
    finally:
        if conn is not None:
            conn.close()
        assert veh.stop() == 0, veh.output()
