"""MAVProxy operates `xdrone vehicle` through its standard input, as a user at its prompt would.

The vehicle has two links: MAVProxy on one, a pymavlink observer on the other that checks the
flight from the vehicle's own telemetry. MAVProxy's output is checked for what a user sees.
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from mavlink_support import MISSIONS, VehicleProcess

pytestmark = pytest.mark.slow
M = mavutil.mavlink


def test_mavproxy_guided_mission_rtl_and_landing(tmp_path, observer, mavproxy):
    veh = VehicleProcess(links=2, speedup="10")
    mp = obs = None
    try:
        obs = observer(veh.ports[1])
        mp = mavproxy(f"udpout:127.0.0.1:{veh.ports[0]}", tmp_path)
        mp.expect(r"Detected vehicle 1:1")
        # MAVLink-FTP gets a NAK, so MAVProxy falls back to the parameter protocol at once
        t0 = time.monotonic()
        mp.expect(r"Received \d+ parameters", timeout=30)
        assert time.monotonic() - t0 < 15
        mp.send("param set DISARM_DELAY 0")  # keep it armed on the ground between our commands
        obs.wait(lambda t: t["PARAM_VALUE"].param_id == "DISARM_DELAY" and t["PARAM_VALUE"].param_value == 0, 10,
                 "the PARAM_VALUE echo (sent to every link)")
        mp.send("param show DISARM_DELAY")
        mp.expect(r"DISARM_DELAY\s+0(\.0+)?\b")
        mp.send("mode GUIDED")
        mp.expect(r"DO_SET_MODE: ACCEPTED")
        mp.expect(r"GUIDED>")
        assert mp.arm() == "ACCEPTED"
        mp.expect(r"\bARMED")
        mp.send("takeoff 5")
        mp.expect(r"NAV_TAKEOFF: ACCEPTED")
        obs.wait(lambda t: t["LOCAL_POSITION_NED"].z < -4.8, 30, "the takeoff to 5 m")

        # a guided move to a point 6 m north, 4 m east of home
        geo = _geo()
        lat, lon, _ = geo.to_lla(6.0, 4.0, 0.0)
        mp.send(f"guided {lat:.7f} {lon:.7f} 5")
        mp.expect(r"DO_REPOSITION: ACCEPTED")
        obs.wait(lambda t: math.hypot(t["LOCAL_POSITION_NED"].x - 6, t["LOCAL_POSITION_NED"].y - 4) < 0.2,
                 30, "arrival at the guided target")

        # a QGC WPL 110 mission, flown in AUTO to its end
        mp.send(f"wp load {MISSIONS / 'square.waypoints'}")
        mp.expect(r"Loaded 7 waypoints")
        mp.expect(r"Sent all 7 waypoints")
        mp.expect(r"MISSION_ACK: TYPE_MISSION: ACCEPTED")
        mp.send("mode AUTO")
        mp.expect(r"AUTO>")
        mp.expect(r"AP: Reached command #6", timeout=60)
        # the observer reads in its own thread: give it a moment to catch up with MAVProxy
        obs.wait(lambda t: obs.reached[-5:] == [2, 3, 4, 5, 6], 10, f"items 2..6 reached ({obs.reached})")
        obs.wait(lambda t: math.hypot(t["LOCAL_POSITION_NED"].x - 10, t["LOCAL_POSITION_NED"].y - 10) < 1.0, 10,
                 "the vehicle at the last waypoint")

        # RTL: back to home and land
        mp.send("mode RTL")
        mp.expect(r"RTL>")
        mp.expect(r"DISARMED", timeout=90)
        obs.wait(lambda t: not t["HEARTBEAT"].base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 10, "disarmed")
        obs.wait(lambda t: math.hypot(t["LOCAL_POSITION_NED"].x, t["LOCAL_POSITION_NED"].y) < 1.0
                 and abs(t["LOCAL_POSITION_NED"].z) < 0.3, 10, "the vehicle on the ground at home")
        obs.wait(lambda t: t["EXTENDED_SYS_STATE"].landed_state == M.MAV_LANDED_STATE_ON_GROUND, 10, "landed state")
        assert any("Land complete" in t for t in obs.texts)
    finally:
        if obs is not None:
            obs.close()
        code = mp.close() if mp is not None else 0
        assert veh.stop() == 0, veh.output()
    assert code is not None


def _geo():
    from autopilot.vehicle import VehicleConfig
    from flightsim.geo import GeoOrigin

    c = VehicleConfig()
    return GeoOrigin(c.home_lat, c.home_lon, c.home_alt)
