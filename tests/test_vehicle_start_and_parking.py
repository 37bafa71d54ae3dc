"""A vehicle starts where it is told, home stays the origin, and disarmed it stays put in wind and gusts."""

from __future__ import annotations

import math

from autopilot.vehicle import Vehicle, VehicleConfig
from flightsim.wind import WindConfig

WIND_MPS, GUST_MPS, LIMIT_M = 6.0, 2.0, 0.05


def test_a_disarmed_vehicle_stays_at_home_in_wind():
    """Wind applied by the SITL from the first tick, estimator running: the parked vehicle does not move."""
    v = Vehicle(VehicleConfig(wind=WindConfig(speed_mps=WIND_MPS, from_deg=0.0, gust_sigma_mps=GUST_MPS)))
    v.run_for(60.0)
    n, e, _ = v.true_position_ned()
    assert math.hypot(n, e) < LIMIT_M
    assert v.sim.on_ground()


def test_the_vehicle_starts_where_it_is_told_and_home_stays_the_origin():
    """A vehicle started at the square's centre is there, on the ground, its estimate in home's frame."""
    v = Vehicle(VehicleConfig(start_ne=(20.0, 20.0)))
    v.run_for(3.0)
    n, e, _ = v.true_position_ned()
    assert abs(n - 20.0) < 0.01 and abs(e - 20.0) < 0.01 and v.sim.on_ground()
    en, ee, _ = v.state.est_pos
    assert abs(en - 20.0) < 1.0 and abs(ee - 20.0) < 1.0  # the estimate is in home's frame too
    assert (v.home.lat_deg, v.home.lon_deg) == (v.config.home_lat, v.config.home_lon)
