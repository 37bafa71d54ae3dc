"""The JSBSim F450 itself: quiet loading, our initial condition, hover throttle, and parked on its skids in wind.

JSBSim's own F450 stands on BOGEY contacts (wheels, rolling friction 0.02 along the body x axis): disarmed,
in 6 m/s from the north, it rolled 397 m in 300 s (with 2 m/s gusts), and gusts rolled it about a metre even
in a wind from the side. The project's copy (flightsim/aircraft/F450) stands on skids (STRUCTURE contacts).
"""

from __future__ import annotations

import math

import pytest

from flight_support import airborne
from flightsim.f450 import AIRCRAFT_DIR, F450, F450Config
from flightsim.geo import GeoOrigin
from flightsim.wind import Wind, WindConfig

WIND_MPS, GUST_MPS, SECONDS, LIMIT_M = 6.0, 2.0, 300.0, 0.05


def test_load_is_quiet(capfd):
    F450()
    out, err = capfd.readouterr()
    assert "INCOMPATIBLE" not in out + err
    assert "Failed to tie" not in out + err
    assert "JSBSim" not in out + err


def test_initial_condition_on_the_ground_at_home_heading_north():
    cfg = F450Config(lat_deg=-35.363261, lon_deg=149.165230, ground_alt_m=584.0)
    m = F450(cfg)
    for _ in range(240):
        m.run()
    lat, lon = m.lat_lon_rad()
    n, e, _ = GeoOrigin(cfg.lat_deg, cfg.lon_deg, cfg.ground_alt_m).to_ned(math.degrees(lat), math.degrees(lon), 0)
    assert math.hypot(n, e) < 0.01
    assert abs(m.height_agl_m()) < 0.01
    assert m.on_ground()
    roll, pitch, yaw = m.attitude()
    assert abs(math.remainder(yaw, 2 * math.pi)) < 1e-3  # north, not the file's 90 deg
    assert abs(roll) < 0.01 and abs(pitch) < 0.01
    assert abs(m.alt_msl_m() - 584.0) < 0.3  # ground level, not 285 m up
    assert m.fdm["fcs/ScasEngage"] == 1.0


def test_throttle_below_hover_stays_on_the_ground_above_climbs():
    m = F450()
    m.set_sticks(0, 0, 0, 0.40)
    for _ in range(480):
        m.run()
    assert m.height_agl_m() < 0.01
    m.set_sticks(0, 0, 0, 0.43)
    for _ in range(480):
        m.run()
    assert m.height_agl_m() > 0.5


def test_hover_throttle_is_about_0_41():
    v = airborne(3.0)
    thr = []
    for _ in range(60):
        v.run_for(v.ctrl_dt)
        thr.append(v.controller.throttle)
    mean = sum(thr) / len(thr)
    assert 0.40 <= mean <= 0.43, mean
    assert abs(v.true_position_ned()[2] + 3.0) < 0.1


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
