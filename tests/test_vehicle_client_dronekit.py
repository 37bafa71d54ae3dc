"""DroneKit-Python (the dronekit2 fork) flies `xdrone vehicle` with the DroneKit documentation's classic script.

Connect with ``wait_ready=True`` the way a SITL is reached (the vehicle sends to a ``udpout``
link, DroneKit listens with ``udpin``), wait for ``is_armable``, GUIDED, arm, ``simple_takeoff``,
``simple_goto``, download the (empty) mission and get home from item 0, upload a mission with
``vehicle.commands``, download it back, fly it in AUTO, RTL and wait for the auto-disarm. Every
wait is bounded in wall-clock time; the vehicle is a real process ended by its own handle.
"""

from __future__ import annotations

import math
import time

import pytest

from mavlink_support import VehicleProcess, free_udp_port

pytestmark = pytest.mark.slow
dronekit = pytest.importorskip("dronekit")

from dronekit import Command, LocationGlobalRelative, VehicleMode, connect  # noqa: E402
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
ALT = 5.0


def wait_until(cond, timeout: float, what: str) -> float:
    """Poll `cond` every 0.1 s of wall-clock time; the seconds it took, or a failed test naming `what`."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if cond():
            return time.monotonic() - start
        time.sleep(0.1)
    pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")


def ned(geo, loc) -> tuple[float, float]:
    """Local (north, east) of a DroneKit location."""
    n, e, _ = geo.to_ned(loc.lat, loc.lon, 0.0)
    return n, e


def fly(vehicle, out: dict) -> None:
    """The classic DroneKit script, recording what a test checks in `out`."""
    from flightsim.geo import GeoOrigin

    reached: list[int] = []
    vehicle.add_message_listener("MISSION_ITEM_REACHED", lambda _v, _n, m: reached.append(m.seq))
    out["version"] = str(vehicle.version)
    out["mission_int"] = vehicle.capabilities.mission_int
    out["armable_s"] = wait_until(lambda: vehicle.is_armable, 30, "is_armable")

    # home from HOME_POSITION (degE7), then as item 0 of a download (float32, as MISSION_ITEM carries it)
    wait_until(lambda: vehicle.home_location is not None, 10, "HOME_POSITION")
    home = vehicle.home_location
    out["home"] = (home.lat, home.lon, home.alt)
    geo = GeoOrigin(home.lat, home.lon, home.alt)
    vehicle._home_location = None  # so that what follows shows the download's item 0 set it
    cmds = vehicle.commands
    cmds.download()
    assert cmds.wait_ready(timeout=20)
    out["empty_count"] = cmds.count
    item0 = vehicle.home_location
    assert item0 is not None, "no home from mission item 0"
    out["home_item0"] = (item0.lat, item0.lon, item0.alt)

    vehicle.mode = VehicleMode("GUIDED")
    wait_until(lambda: vehicle.mode.name == "GUIDED", 10, "GUIDED")
    vehicle.armed = True
    wait_until(lambda: vehicle.armed, 10, "armed")
    vehicle.simple_takeoff(ALT)
    wait_until(lambda: vehicle.location.global_relative_frame.alt >= ALT * 0.95, 60, "take-off altitude")

    lat, lon, _ = geo.to_lla(8.0, 6.0, 0.0)
    vehicle.simple_goto(LocationGlobalRelative(lat, lon, ALT))
    wait_until(lambda: math.dist(ned(geo, vehicle.location.global_frame), (8.0, 6.0)) < 0.5, 60, "simple_goto")
    out["goto"] = ned(geo, vehicle.location.global_frame)

    # upload: keep home (item 0), then three waypoints; DroneKit answers MISSION_REQUEST only
    points = [(12.0, 6.0), (12.0, 12.0), (6.0, 12.0)]
    cmds.clear()
    for n, e in points:
        plat, plon, _ = geo.to_lla(n, e, 0.0)
        cmds.add(Command(0, 0, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 0, 0,
                         plat, plon, ALT))
    cmds.upload(timeout=20)
    cmds.download()
    assert cmds.wait_ready(timeout=20)
    out["downloaded"] = [geo.to_ned(c.x, c.y, 0.0)[:2] for c in cmds]
    out["downloaded_alt"] = [c.z for c in cmds]

    vehicle.mode = VehicleMode("AUTO")
    wait_until(lambda: vehicle.mode.name == "AUTO", 10, "AUTO")
    wait_until(lambda: len(points) in reached, 120, "the last waypoint reached")
    out["reached"] = list(reached)
    # "reached" fires inside the waypoint radius; then AUTO holds at the last waypoint, as ArduCopter does
    end = points[-1]
    wait_until(lambda: math.dist(ned(geo, vehicle.location.global_frame), end) < 0.5, 30, "holding at the end")
    out["mission_end"] = ned(geo, vehicle.location.global_frame)

    vehicle.mode = VehicleMode("RTL")
    wait_until(lambda: not vehicle.armed, 120, "RTL landing and auto-disarm")
    out["landed"] = ned(geo, vehicle.location.global_frame)
    out["landed_alt"] = vehicle.location.global_relative_frame.alt


def test_dronekit_classic_script():
    port = free_udp_port()
    veh = VehicleProcess(speedup="5", extra_links=(f"udpout:127.0.0.1:{port}",))
    out: dict = {}
    vehicle = None
    try:
        vehicle = connect(f"udpin:127.0.0.1:{port}", wait_ready=True, timeout=60, heartbeat_timeout=30)
        fly(vehicle, out)
    finally:
        if vehicle is not None:
            vehicle.close()
        code = veh.stop()
    assert code == 0, veh.output()
    assert out["version"] == "APM:Copter-4.5.7" and out["mission_int"]
    assert out["armable_s"] < 10  # the GPS fix and the settling estimator take ~2 s of simulation
    assert out["empty_count"] == 0  # home only: DroneKit does not count item 0
    assert abs(out["home"][0] - 47.397742) < 1e-6 and abs(out["home"][2] - 488.0) < 0.5
    assert out["home_item0"] == pytest.approx(out["home"], abs=1e-5)
    assert math.dist(out["goto"], (8.0, 6.0)) < 0.5
    # DroneKit's Command is MISSION_ITEM: float32 degrees, up to 0.4 m off at 47 deg
    assert [pytest.approx(p, abs=0.5) for p in out["downloaded"]] == [(12.0, 6.0), (12.0, 12.0), (6.0, 12.0)]
    assert out["downloaded_alt"] == [ALT] * 3
    assert out["reached"][:3] == [1, 2, 3]
    assert math.dist(out["mission_end"], (6.0, 12.0)) < 0.6
    assert math.hypot(*out["landed"]) < 1.0 and abs(out["landed_alt"]) < 0.5
