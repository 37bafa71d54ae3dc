"""MAVSDK-Python 4.x (the native binding: `from mavsdk.asyncio import Mavsdk`) flies `xdrone vehicle`.

Connect, read position and home, arm, take off, goto_location, upload a raw mission and fly it,
land. MAVSDK treats the vehicle as the ArduPilot it claims to be (HEARTBEAT autopilot
ARDUPILOTMEGA), so this also checks that claim holds for MAVSDK's ArduPilot code paths.
"""

from __future__ import annotations

import asyncio
import math

import pytest

from mavlink_support import VehicleProcess

pytestmark = pytest.mark.slow
mavsdk = pytest.importorskip("mavsdk.asyncio")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402


async def first(gen, cond=lambda x: True, timeout: float = 30.0):
    """The first item of an async generator satisfying cond (wall-clock timeout)."""
    async def _run():
        async for item in gen:
            if cond(item):
                return item
    try:
        return await asyncio.wait_for(_run(), timeout)
    finally:
        await gen.aclose()


def item(seq, command, lat, lon, alt, frame=6, current=0):
    """A MISSION_ITEM_INT as MAVSDK's mission_raw takes it (lat/lon in degE7)."""
    return MissionItem(seq=seq, frame=frame, command=command, current=current, autocontinue=1, param1=0.0,
                       param2=0.0, param3=0.0, param4=float("nan"), x=int(round(lat * 1e7)),
                       y=int(round(lon * 1e7)), z=float(alt), mission_type=0)


async def fly(port: int) -> dict:
    from flightsim.geo import GeoOrigin

    out: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpout://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=30.0)
        assert system is not None, "MAVSDK found no autopilot"
        tel, action, mission = TelemetryAsync(system), ActionAsync(system), MissionRawAsync(system)

        await first(tel.subscribe_health(), lambda h: h.is_global_position_ok and h.is_home_position_ok)
        home = await first(tel.subscribe_home())
        pos = await first(tel.subscribe_position())
        out["home"] = (home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)
        out["start"] = (pos.latitude_deg, pos.longitude_deg, pos.relative_altitude_m)
        geo = GeoOrigin(*out["home"])

        await action.set_takeoff_altitude(5.0)
        for _ in range(40):  # the pre-arm checks pass once the estimator has settled
            try:
                await action.arm()
                break
            except Exception:
                await asyncio.sleep(0.25)
        await first(tel.subscribe_armed(), lambda armed: armed)
        await action.takeoff()
        await first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 4.7)

        lat, lon, _ = geo.to_lla(8.0, 6.0, 0.0)
        await action.goto_location(lat, lon, home.absolute_altitude_m + 5.0, 0.0)
        arrived = await first(tel.subscribe_position(), lambda p: near(geo, p, 8.0, 6.0, 0.3))
        out["goto"] = geo.to_ned(arrived.latitude_deg, arrived.longitude_deg, arrived.absolute_altitude_m)

        # raw mission: item 0 is home for an ArduPilot, then waypoints
        points = [(12.0, 6.0), (12.0, 12.0), (6.0, 12.0)]
        items = [item(0, 16, home.latitude_deg, home.longitude_deg, 0.0, frame=0, current=1)]
        for i, (n, e) in enumerate(points, 1):
            plat, plon, _ = geo.to_lla(n, e, 0.0)
            items.append(item(i, 16, plat, plon, 5.0))
        await mission.upload_mission(items)
        downloaded = await mission.download_mission()
        out["downloaded"] = len(downloaded)
        await mission.start_mission()
        progress = await first(tel_progress(mission), lambda p: p.total == 4 and p.current >= p.total, 60)
        out["progress"] = (progress.current, progress.total)
        p = await first(tel.subscribe_position())
        out["mission_end"] = geo.to_ned(p.latitude_deg, p.longitude_deg, p.absolute_altitude_m)

        await action.land()
        await first(tel.subscribe_armed(), lambda armed: not armed, 60)
        p = await first(tel.subscribe_position())
        out["landed"] = geo.to_ned(p.latitude_deg, p.longitude_deg, p.absolute_altitude_m)
    return out


def near(geo, p, n, e, tol) -> bool:
    """True when MAVSDK's position p is within tol metres (horizontally) of local (n, e)."""
    pn, pe, _ = geo.to_ned(p.latitude_deg, p.longitude_deg, p.absolute_altitude_m)
    return math.hypot(pn - n, pe - e) < tol


def tel_progress(mission):
    return mission.subscribe_mission_progress()


def test_mavsdk_connect_takeoff_goto_mission_land():
    veh = VehicleProcess(speedup="5")
    try:
        out = asyncio.run(asyncio.wait_for(fly(veh.ports[0]), 240))
    finally:
        code = veh.stop()
    assert code == 0, veh.output()
    assert abs(out["home"][0] - 47.397742) < 1e-6 and abs(out["home"][2] - 488.0) < 0.5
    assert abs(out["start"][2]) < 0.5
    n, e, d = out["goto"]
    assert math.hypot(n - 8, e - 6) < 0.3 and abs(d + 5) < 0.5
    assert out["downloaded"] == 4 and out["progress"] == (4, 4)  # MAVSDK counts home for an ArduPilot
    n, e, d = out["mission_end"]
    assert math.hypot(n - 6, e - 12) < 1.0
    n, e, d = out["landed"]
    assert abs(d) < 0.5
