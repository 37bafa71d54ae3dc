"""RTL, AUTO missions, fence breach by wind, the GCS heartbeat failsafe, BRAKE and LOITER."""

from __future__ import annotations

import math

import pytest

from autopilot.mission_items import MissionItem
from autopilot.modes import AUTO, BRAKE, GUIDED, LAND, LOITER, RTL
from autopilot.vehicle import LANDED_LANDING
from flight_support import FakeClock, airborne, ready


def run_until(v, cond, limit: float) -> bool:
    t0 = v.time_s
    while v.time_s - t0 < limit:
        v.run_for(0.1)
        if cond():
            return True
    return False


def test_rtl_climbs_returns_and_lands():
    v = airborne(3.0)
    v.params.set("RTL_ALT", 600)
    v.params.set("RTL_LOIT_TIME", 500)
    assert v.set_position_target_local(8.0, 6.0, -3.0).ok
    v.run_for(7.0)
    assert v.rtl().ok and v.mode == RTL
    peak = [0.0]

    def watch():
        peak[0] = max(peak[0], -v.true_position_ned()[2])
        return not v.armed
    assert run_until(v, watch, 40.0)
    assert peak[0] == pytest.approx(6.0, abs=0.25)  # climbed to RTL_ALT first
    n, e, d = v.true_position_ned()
    assert math.hypot(n, e) < 0.3 and abs(d) < 0.05
    assert "Land complete" in [t for _, _, t in v.statustext_log]


def test_rtl_above_rtl_alt_keeps_its_altitude():
    v = airborne(8.0)
    v.params.set("RTL_ALT", 300)
    assert v.set_position_target_local(5.0, 0.0, -8.0).ok
    v.run_for(5.0)
    assert v.rtl().ok
    v.run_for(4.0)
    assert v.true_position_ned()[2] == pytest.approx(-8.0, abs=0.3)
    assert run_until(v, lambda: v.landed_state == LANDED_LANDING, 20.0)


def mission(v, points, alt=3.0, end=20):
    lat0, lon0, alt0 = v.geo.to_lla(0, 0, 0)
    items = [MissionItem(0, 16, 0, x=lat0, y=lon0, z=alt0), MissionItem(1, 22, 3, z=alt)]
    for n, e in points:
        lat, lon, _ = v.geo.to_lla(n, e, 0)
        items.append(MissionItem(len(items), 16, 3, x=lat, y=lon, z=alt))
    items.append(MissionItem(len(items), end, 3))
    return items


def test_auto_mission_flies_every_item_and_reports_it():
    v = ready()
    v.params.set("RTL_ALT", 300)
    v.params.set("RTL_LOIT_TIME", 0)
    items = mission(v, [(4, 4), (4, 8), (8, 8)])
    assert v.set_mission(items).ok and v.mission_count == 6
    reached, current = [], []
    v.on_mission_item_reached.connect(reached.append)
    v.on_mission_current.connect(current.append)
    assert v.arm().ok
    assert v.set_mode(AUTO).ok
    positions = []

    def watch():
        if reached and len(positions) < len(reached):
            positions.append(v.true_position_ned())
        return not v.armed
    assert run_until(v, watch, 80.0)
    assert reached == [1, 2, 3, 4, 5]
    assert current[:5] == [1, 2, 3, 4, 5] or current[-5:] == [1, 2, 3, 4, 5]
    assert positions[1][:2] == pytest.approx((4, 4), abs=0.6)
    assert positions[3][:2] == pytest.approx((8, 8), abs=0.6)
    log = [t for _, _, t in v.statustext_log]
    assert "Reached command #3" in log and "Mission complete" in log
    assert math.hypot(*v.true_position_ned()[:2]) < 0.3  # RTL at the end


def test_auto_land_item_and_mission_items_download():
    v = ready()
    items = mission(v, [(3, 3)], end=21)
    assert v.set_mission(items).ok
    down = v.mission_items()
    assert len(down) == len(items) and down[0].x == pytest.approx(v.home.lat_deg)
    assert v.arm().ok and v.start_mission().ok and v.mode == AUTO
    assert run_until(v, lambda: not v.armed, 40.0)
    assert v.true_position_ned()[:2] == pytest.approx((3, 3), abs=0.6)  # lands where it can stop


def test_mission_refusals():
    v = ready()
    assert v.set_mode(AUTO).ok  # disarmed: any mode (ArduCopter); arming checks the mission
    assert v.arm().reason == "Arm: AUTO mission must start with a takeoff"
    assert v.set_mode(GUIDED).ok and v.arm().ok
    assert v.set_mode(AUTO).reason == "Mode change failed: AUTO needs a mission"
    assert v.disarm().ok
    lat, lon, _ = v.geo.to_lla(60.0, 5.0, 0)
    bad = [MissionItem(0, 16), MissionItem(1, 22, z=3), MissionItem(2, 16, 3, x=lat, y=lon, z=3)]
    res = v.set_mission(bad)
    assert not res.ok and res.reason.startswith("Fence: ") and "item 2" in res.reason
    assert not v.set_mission([MissionItem(0, 16), MissionItem(5, 16)]).ok
    assert not v.set_mission([MissionItem(0, 16), MissionItem(1, 4242)]).ok
    assert not v.set_mission([MissionItem(0, 16), MissionItem(1, 16, x=float("nan"))]).ok
    assert v.mission_count == 0
    good = mission(v, [(2, 2)])
    assert v.set_mission(good).ok
    assert v.set_mission_current(2).ok and v.mission_seq == 2
    assert not v.set_mission_current(42).ok
    assert v.clear_mission().ok and v.mission_count == 0
    # on the ground, AUTO needs a takeoff first
    from dataclasses import replace
    assert v.set_mission([good[0], replace(good[2], seq=1)]).ok
    assert v.arm().ok
    assert not v.set_mode(AUTO).ok


def test_wind_breach_brakes_and_returns_inside():
    v = airborne(4.0)
    v.params.set("FENCE_MARGIN", 0.1)
    assert v.set_position_target_local(20.0, 39.9, -4.0).ok
    v.run_for(25.0)
    modes = []
    v.on_statustext.connect(lambda sev, text: modes.append(v.mode))
    v.params.set("SIM_WIND_DIR", 270)  # from the west: pushes the drone east, out of the square
    v.params.set("SIM_WIND_SPD", 20)
    assert run_until(v, lambda: v.mode == BRAKE, 5.0)
    assert any("Fence breached: east edge" in t for _, _, t in v.statustext_log)
    assert run_until(v, lambda: v.mode == GUIDED, 20.0)
    assert "Fence: back inside" in [t for _, _, t in v.statustext_log]
    v.run_for(5.0)
    n, e, _ = v.true_position_ned()
    assert e <= 40.0 and v.fence.breach(*v.position_ned) is None


def test_fence_action_rtl():
    v = airborne(3.0)
    v.params.set("FENCE_ACTION", 1)
    v.params.set("FENCE_MARGIN", 0.1)
    v.params.set("FENCE_E_MAX", 2.0)  # shrink the fence under the vehicle
    assert v.set_position_target_local(1.0, 2.0, -3.0).ok
    v.params.set("SIM_WIND_DIR", 270)
    v.params.set("SIM_WIND_SPD", 20)
    assert run_until(v, lambda: v.mode == RTL, 20.0)
    v.run_for(3.0)  # still outside while it climbs: announced once, RTL not restarted
    log = [t for _, _, t in v.statustext_log]
    assert sum(t.startswith("Fence breached") for t in log) == 1
    assert sum(t.startswith("Mode RTL") for t in log) == 1


def test_failsafe_while_landing_keeps_landing():
    clock = FakeClock()
    v = airborne(3.0, wall_clock=clock)
    v.gcs_heartbeat()
    assert v.land().ok
    clock.t += 10.0
    v.run_for(0.3)
    assert v.mode == LAND
    assert any("continuing LAND" in t for _, _, t in v.statustext_log)


def test_gcs_failsafe_on_wall_clock_brakes_then_lands():
    clock = FakeClock()
    v = airborne(3.0, wall_clock=clock)
    v.gcs_heartbeat()
    v.params.set("FS_GCS_HOLD", 2)
    # a fast simulation: 30 simulated seconds within one wall second must NOT trip it
    clock.t += 1.0
    v.run_for(30.0)
    assert v.mode == GUIDED and not v.failsafe.active
    v.gcs_heartbeat()
    clock.t += 6.0  # > FS_GCS_TIMEOUT (5 s) of wall time without a heartbeat
    v.run_for(0.2)
    assert v.mode == BRAKE and v.failsafe.active
    assert any("GCS Failsafe" in t for _, _, t in v.statustext_log)
    v.run_for(2.5)
    assert v.mode == LAND
    v.gcs_heartbeat()
    v.run_for(0.2)
    assert not v.failsafe.active and "GCS Failsafe Cleared" in [t for _, _, t in v.statustext_log]
    assert run_until(v, lambda: not v.armed, 15.0)


@pytest.mark.parametrize("action,mode", [(1, RTL), (5, LAND)])
def test_gcs_failsafe_actions(action, mode):
    clock = FakeClock()
    v = airborne(3.0, wall_clock=clock)
    v.params.set("FS_GCS_ENABLE", action)
    v.gcs_heartbeat()
    clock.t += 10.0
    v.run_for(0.2)
    assert v.mode == mode


def test_failsafe_disabled_or_never_seen_gcs():
    clock = FakeClock()
    v = airborne(3.0, wall_clock=clock)
    clock.t += 100.0
    v.run_for(0.5)
    assert v.mode == GUIDED  # no GCS ever: nothing to lose
    v.params.set("FS_GCS_ENABLE", 0)
    v.gcs_heartbeat()
    clock.t += 100.0
    v.run_for(0.5)
    assert v.mode == GUIDED


def test_brake_and_loiter_hold_position():
    v = airborne(3.0)
    assert v.set_position_target_local(30.0, 0.5, -3.0).ok
    v.run_for(2.0)  # moving fast
    assert v.groundspeed > 2.0
    assert v.set_mode(BRAKE).ok
    v.run_for(5.0)
    p1 = v.true_position_ned()
    v.run_for(2.0)
    assert math.dist(p1, v.true_position_ned()) < 0.1
    assert 2.0 < p1[0] < 12.0
    assert v.set_mode(LOITER).ok
    v.run_for(2.0)
    assert math.dist(p1, v.true_position_ned()) < 0.15
