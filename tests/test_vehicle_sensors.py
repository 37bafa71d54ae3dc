"""Sensors: seeded noise, GPS fix, the range sensor, edge-triggered finds and respawn."""

from __future__ import annotations

import statistics

from flightsim.geo import GeoOrigin
from flightsim.sensors import SensorConfig, SensorSuite
from flightsim.world import MailboxWorld, WorldConfig
from flightsim.wind import Wind, WindConfig
from autopilot.vehicle import Vehicle, VehicleConfig
from flight_support import airborne

GEO = GeoOrigin(47.0, 8.0, 400.0)


def gps_series(seed: int, n: int = 50, **kw):
    s = SensorSuite(SensorConfig(seed=seed, **kw), MailboxWorld(WorldConfig(), seed=0))
    out = []
    for i in range(n):
        r = s.gps.sample(2.0 + i * 0.1, (10.0, 20.0, -5.0), (1.0, 0.0, 0.0), GEO.to_lla)
        out.append((r.north, r.east, r.down, r.vn))
    return out


def test_same_seed_same_noise_other_seed_other_noise():
    assert gps_series(7) == gps_series(7)
    assert gps_series(7) != gps_series(8)


def test_noise_matches_the_configuration():
    xs = [r[0] for r in gps_series(3, n=2000, gps_noise_m=0.5)]
    assert abs(statistics.mean(xs) - 10.0) < 0.05
    assert 0.45 < statistics.stdev(xs) < 0.55


def test_gps_fix_type_and_satellites():
    s = SensorSuite(SensorConfig(gps_fix_delay_s=1.0), MailboxWorld())
    early = s.gps.sample(0.5, (0, 0, 0), (0, 0, 0), GEO.to_lla)
    assert early.fix_type < 3 and not early.has_3d_fix
    late = s.gps.sample(1.5, (0, 0, 0), (0, 0, 0), GEO.to_lla)
    assert late.fix_type == 3 and late.satellites == 12
    s.config.gps_satellites = 4
    assert s.gps.sample(2.0, (0, 0, 0), (0, 0, 0), GEO.to_lla).fix_type < 3


def test_vehicle_runs_are_deterministic():
    def trace():
        v = Vehicle(VehicleConfig(sensors=SensorConfig(seed=5)))
        v.run_for(3.0)
        return v.position_ned, v.gps.north, v.attitude
    assert trace() == trace()


def test_range_sensor_noise_is_seeded_and_clipped():
    world = MailboxWorld(WorldConfig(mailboxes=[(0.5, 0.5)]))
    s = SensorSuite(SensorConfig(range_noise_m=1.0, seed=1), world)
    rs = [s.range.measure(0.5, 0.5) for _ in range(200)]
    assert min(rs) >= 0.0 and max(rs) <= world.config.max_range
    assert len(set(rs)) > 100


def test_wind_gusts_are_seeded():
    a = Wind(WindConfig(speed_mps=3, from_deg=270, gust_sigma_mps=1.0, seed=4))
    b = Wind(WindConfig(speed_mps=3, from_deg=270, gust_sigma_mps=1.0, seed=4))
    sa = [a.update(0.1) for _ in range(100)]
    assert sa == [b.update(0.1) for _ in range(100)]
    assert abs(statistics.mean(w[1] for w in sa) - 3.0) < 1.0  # from the west: blowing east


def test_find_is_edge_triggered_and_respawns():
    world = WorldConfig(mailboxes=[(2.5, 2.5), (4.5, 2.5)], respawn=True)
    v = airborne(3.0, VehicleConfig(world=world))
    finds = []
    v.on_find.connect(finds.append)
    assert v.finds == 0
    assert abs(v.range_m - v.world.range_to(*v.true_position_ned()[:2])) < 0.05  # sampled at 10 Hz
    assert v.set_position_target_local(2.5, 2.5, -3.0).ok
    v.run_for(6.0)
    assert v.finds == 1 and finds == [1]
    assert v.world.mailbox == (4.5, 2.5)  # respawned
    assert abs(v.range_m - 2.0) < 0.1
    v.run_for(3.0)  # hovering where the first one was: nothing new
    assert v.finds == 1
    assert v.set_position_target_local(4.5, 2.5, -3.0).ok
    v.run_for(5.0)
    assert v.finds == 2 and finds == [1, 2]


def test_episodic_find_counts_once_while_inside():
    v = airborne(3.0, VehicleConfig(world=WorldConfig(mailboxes=[(1.5, 0.5)], respawn=False)))
    assert v.set_position_target_local(1.5, 0.5, -3.0).ok
    v.run_for(8.0)
    assert v.finds == 1 and v.range_m < 0.5


def test_reset_world_starts_a_new_episode():
    v = airborne(3.0, VehicleConfig(world=WorldConfig(mailboxes=[(0.5, 0.5)])))
    assert v.set_position_target_local(0.5, 0.5, -3.0).ok
    v.run_for(5.0)
    assert v.finds == 1
    v.reset_world(seed=3)
    assert v.finds == 0
    v.run_for(1.0)
    assert v.finds == 0  # still inside the radius of the same fixed mailbox: no new edge
