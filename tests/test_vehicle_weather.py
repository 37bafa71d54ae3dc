"""The vehicle in wind and gusts (short version; bench/faults_weather.py runs the whole sweep).

Real `xdrone vehicle --wind-speed S --wind-dir D --wind-gust G --speedup max` flown by pymavlink: in two
wind cases the flight completes and the TRUE position (SIM_STATE) never leaves the fence by more than
FENCE_MARGIN, also while holding the downwind fence line; above TKOFF_WIND_MAX a takeoff is refused
with a reason instead of tried.
"""

from __future__ import annotations

import statistics

import pytest
from pymavlink import mavutil

from autopilot import mission_items as msn
from autopilot.modes import AUTO, GUIDED
from autopilot.vehicle import VehicleConfig
from faults_plans import weather_flight
from faults_support import Autotest
from flight_support import ready
from flightsim.wind import WindConfig

M = mavutil.mavlink
FENCE_MARGIN_M = 1.0


@pytest.mark.slow
# Settled means within `tol` of the target. In 3 m/s gusts the hold error's 95th percentile is 0.16-0.18 m (24 wind
# seeds, at 20 and 60 Hz control alike, docs/vehicle-speed.md), so within 0.1 m three moves of four stay unsettled
# in about one flight in 24 whatever the controller; within 0.15 m none did.
@pytest.mark.parametrize("speed, from_deg, gust, tol", [(8.0, 45.0, 3.0, 0.15), (6.0, 270.0, 2.0, 0.1)])
def test_flight_in_wind_completes_inside_the_fence(speed, from_deg, gust, tol):
    at = Autotest("--wind-speed", f"{speed:g}", "--wind-dir", f"{from_deg:g}", "--wind-gust", f"{gust:g}",
                  "--stream-cap", "5000")
    try:
        at.set_param("SR_BUDGET_BPS", 0)
        # 8 m/s with 3 m/s gusts is over the 10 m/s takeoff limit about one instant in four: this test is about
        # the flight (the next one is about the limit)
        at.set_param("TKOFF_WIND_MAX", 15)
        result = weather_flight(at, from_deg, moves=4, edge_moves=2, tolerance=tol)
    finally:
        at.close()
    assert result["excursion_m"] < FENCE_MARGIN_M
    assert statistics.median(result["settle_s"]) < 4.0  # most moves settle (gusts may leave one unsettled)
    assert max(result["overshoot_m"]) < 0.3


@pytest.mark.slow
def test_takeoff_is_refused_above_the_wind_limit():
    at = Autotest("--wind-speed", "12", "--wind-dir", "90", "--wind-gust", "1")
    try:
        at.wait_ready_to_arm()
        at.change_mode("GUIDED")
        assert at.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        ack = at.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
        assert ack.result == M.MAV_RESULT_DENIED
        text = at.wait_text("Takeoff: wind ")
        assert text.endswith("m/s > TKOFF_WIND_MAX 10 m/s"), text
        assert 11.0 < float(text.split()[2]) < 13.0
        at.delay_sim(3.0)
        assert abs(at.position()[2]) < 0.2  # still on the ground
        at.set_param("TKOFF_WIND_MAX", 15)  # the limit, not anything else, refused it
        assert at.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0).result == M.MAV_RESULT_ACCEPTED
    finally:
        at.close()


def test_auto_takeoffs_are_refused_above_the_wind_limit_too():
    """Arming in AUTO, switching to AUTO armed on the ground and MISSION_START all start a takeoff."""
    v = ready(VehicleConfig(start_ne=(20.0, 20.0), wind=WindConfig(speed_mps=12.0, from_deg=0.0)))
    lat, lon, _ = v.geo.to_lla(20.0, 20.0, 0.0)
    home = msn.MissionItem(0, msn.NAV_WAYPOINT, msn.FRAME_GLOBAL, x=lat, y=lon)
    items = [home, msn.MissionItem(1, msn.NAV_TAKEOFF, x=lat, y=lon, z=5.0)]
    assert v.set_mission(items).ok
    assert v.set_mode(AUTO).ok  # disarmed: allowed
    res = v.arm()
    assert not res.ok and res.reason.startswith("Arm: wind ") and "TKOFF_WIND_MAX" in res.reason
    assert v.set_mode(GUIDED).ok and v.arm().ok
    res = v.set_mode(AUTO)
    assert not res.ok and "TKOFF_WIND_MAX" in res.reason and v.mode == GUIDED
    res = v.start_mission()
    assert not res.ok and "TKOFF_WIND_MAX" in res.reason
    v.params.set("TKOFF_WIND_MAX", 0)  # 0: no limit
    assert v.start_mission().ok and v.mode == AUTO


def test_every_control_rate_meets_the_same_gusts():
    """Gusts move on at WIND_RATE_HZ (20 Hz), not per control step: comparing control rates that are multiples of it
    compares controllers, not winds."""
    from autopilot.vehicle import Vehicle

    def gusts(rate_hz: float, seed: int = 1) -> list[tuple[float, float]]:
        v = Vehicle(VehicleConfig(control_rate_hz=rate_hz, wind=WindConfig(8.0, 45.0, 3.0, seed=seed)))
        out = []
        for _ in range(20):
            v.run_for(0.1)
            out.append(v.sim.wind_ne())
        return out

    assert gusts(20.0) == gusts(60.0) == gusts(40.0)
    assert gusts(20.0) != gusts(20.0, seed=2)  # the seed is the wind's (xdrone vehicle --wind-seed)
    assert len(set(gusts(20.0))) == 20  # and they do move
