"""The JSBSim F450 itself: quiet loading, our initial condition, hover throttle."""

from __future__ import annotations

import math

from flight_support import airborne
from flightsim.f450 import F450, F450Config
from flightsim.geo import GeoOrigin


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

