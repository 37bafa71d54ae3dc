"""Issue 9 defect 2: the parked drone rolled away in wind.

JSBSim's F450 stands on BOGEY contacts (wheels, rolling friction 0.02 along the body x axis):
disarmed, in 6 m/s from the north, it rolled 397 m in 300 s (with 2 m/s gusts), and gusts
rolled it about a metre even in a wind from the side. The project's copy of the F450
(flightsim/aircraft/F450) stands on skids (STRUCTURE contacts): it must stay put.
"""

from __future__ import annotations

import math

import pytest

from autopilot.vehicle import Vehicle, VehicleConfig
from flightsim.f450 import AIRCRAFT_DIR, F450, F450Config
from flightsim.geo import GeoOrigin
from flightsim.wind import Wind, WindConfig

WIND_MPS, GUST_MPS, SECONDS, LIMIT_M = 6.0, 2.0, 300.0, 0.05


def _parked_excursion(from_deg: float, seed: int = 7) -> float:
    """Largest horizontal distance from where it started of a disarmed F450 over SECONDS in wind and gusts."""
    cfg = F450Config()
    m = F450(cfg)
    geo = GeoOrigin(cfg.lat_deg, cfg.lon_deg, cfg.ground_alt_m)
    wind = Wind(WindConfig(speed_mps=WIND_MPS, from_deg=from_deg, gust_sigma_mps=GUST_MPS, seed=seed))
    ticks = 6  # the wind changes at 40 Hz, as the vehicle's control loop updates it
    worst = 0.0
    for i in range(int(SECONDS * cfg.rate_hz / ticks)):
        m.set_wind_ned(*wind.update(ticks * m.dt))
        for _ in range(ticks):
            m.run()
        if i % 10 == 0:
            lat, lon = m.lat_lon_rad()
            n, e, _ = geo.to_ned(math.degrees(lat), math.degrees(lon), 0.0)
            worst = max(worst, math.hypot(n, e))
    assert m.on_ground()
    return worst


def test_the_model_is_our_copy_on_skids():
    m = F450()
    assert m.fdm.get_aircraft_path().rstrip("/").endswith(AIRCRAFT_DIR.rstrip("/").split("/")[-1])
    assert m.fdm["contact/unit[1]/WOW"] == 1.0  # STRUCTURE contacts (skids), not gear/unit[i] (wheels)
    assert m.on_ground()


@pytest.mark.parametrize("from_deg", range(0, 360, 45))
def test_a_parked_drone_stays_put_in_wind_and_gusts(from_deg):
    assert _parked_excursion(from_deg) < LIMIT_M


def test_a_disarmed_vehicle_stays_at_home_in_wind():
    """The same through the vehicle (wind applied by the SITL from the first tick, estimator running)."""
    v = Vehicle(VehicleConfig(wind=WindConfig(speed_mps=WIND_MPS, from_deg=0.0, gust_sigma_mps=GUST_MPS)))
    v.run_for(60.0)
    n, e, _ = v.true_position_ned()
    assert math.hypot(n, e) < LIMIT_M
    assert v.sim.on_ground()


def test_the_vehicle_starts_where_it_is_told_and_home_stays_the_origin():
    """Issue 9 defect 1: `xdrone vehicle` puts the drone inside the square (its centre by default), not on the fence's corner."""
    import argparse

    from xdrone.commands import vehicle as cmd

    parser = argparse.ArgumentParser()
    cmd.add_arguments(parser)
    assert cmd.build_config(parser.parse_args([])).start_ne == (20.0, 20.0)
    assert cmd.build_config(parser.parse_args(["--start", "5,7"])).start_ne == (5.0, 7.0)
    for bad in ("0,5", "5,40", "-1,3", "5"):
        with pytest.raises(Exception):
            cmd.build_config(parser.parse_args([f"--start={bad}"]))
    v = Vehicle(VehicleConfig(start_ne=(20.0, 20.0)))
    v.run_for(3.0)
    n, e, _ = v.true_position_ned()
    assert abs(n - 20.0) < 0.01 and abs(e - 20.0) < 0.01 and v.sim.on_ground()
    en, ee, _ = v.state.est_pos
    assert abs(en - 20.0) < 1.0 and abs(ee - 20.0) < 1.0  # the estimate is in home's frame too
    assert (v.home.lat_deg, v.home.lon_deg) == (v.config.home_lat, v.config.home_lon)
