"""The geofence (autopilot/safety/fence.py): targets at an edge, breaches by edge, the way back inside.

The default fence is the 40 x 40 task square, where the north and east limits are equal; the 60 x 20 box
below tells them apart, so a check of east against a north limit (or the reverse) fails here.
"""

from __future__ import annotations

import pytest

from autopilot.params import ParamTable
from autopilot.safety.fence import TARGET_TOLERANCE_M, Fence, FenceConfig
from flight_support import airborne

LONG = FenceConfig(n_min=0.0, n_max=60.0, e_min=0.0, e_max=20.0)  # 60 m north by 20 m east
OFFSET = FenceConfig(n_min=-10.0, n_max=50.0, e_min=5.0, e_max=25.0)  # no edge at 0, no two limits equal


@pytest.mark.parametrize("north, east", [(3.0, -0.001), (3.0, -0.05), (-0.01, 10.0), (40.02, 40.0), (20.0, 40.1)])
def test_targets_a_hair_outside_an_edge_are_accepted(north, east):
    assert Fence().check_target(north, east, -5.0) is None  # MAVProxy `position 3 0 0` from home


@pytest.mark.parametrize("north, east", [(-0.5, 10.5), (10.5, 40.5), (40.5, 3.5), (3.5, -0.5), (3.0, -0.3)])
def test_a_move_off_the_square_is_still_refused(north, east):
    reason = Fence().check_target(north, east, -5.0)
    assert reason is not None and reason.startswith("Fence: ")


def test_tolerance_never_exceeds_the_margin():
    assert 0 < TARGET_TOLERANCE_M < 0.5
    assert Fence(FenceConfig(margin=0.0)).check_target(3.0, -0.001, -5.0) is not None


@pytest.mark.parametrize("north, east", [(50.0, 10.0), (59.9, 19.9), (30.0, 0.1), (0.1, 19.9), (60.1, 20.1)])
def test_a_long_fence_accepts_targets_north_of_its_east_limit(north, east):
    """North up to 60 m is inside although 60 > the east limit of 20 m."""
    assert Fence(LONG).check_target(north, east, -5.0) is None


@pytest.mark.parametrize("north, east", [(10.0, 30.0), (10.0, 20.5), (30.0, 59.0), (60.5, 10.0), (-0.5, 10.0),
                                         (10.0, -0.5)])
def test_a_long_fence_refuses_targets_east_of_its_east_limit_and_past_the_others(north, east):
    """East past 20 m is outside although it is within the north limit of 60 m."""
    reason = Fence(LONG).check_target(north, east, -5.0)
    assert reason is not None and reason.startswith("Fence: ")
    assert "N 0..60 E 0..20 m" in reason  # the box as configured, each limit under its own name


@pytest.mark.parametrize("north, east, edge", [(62.0, 10.0, "north edge by 2.0 m"), (-2.5, 10.0, "south edge by 2.5 m"),
                                               (30.0, 22.5, "east edge by 2.5 m"), (30.0, -3.0, "west edge by 3.0 m")])
def test_a_long_fence_names_the_breached_edge(north, east, edge):
    assert Fence(LONG).breach(north, east, -5.0) == edge


@pytest.mark.parametrize("north, east", [(55.0, 5.0), (60.9, 20.9), (-0.9, 10.0), (30.0, -0.9)])
def test_a_long_fence_is_not_breached_inside_or_within_the_margin(north, east):
    assert Fence(LONG).breach(north, east, -5.0) is None


def test_a_long_fence_returns_a_drone_inside_each_limit_separately():
    fence = Fence(LONG)
    assert fence.inside_point(70.0, 30.0, -5.0) == (59.5, 19.5, -5.0)
    assert fence.inside_point(45.0, 30.0, -5.0) == (45.0, 19.5, -5.0)  # only east was out
    assert fence.inside_point(70.0, 15.0, -5.0) == (59.5, 15.0, -5.0)  # only north was out
    assert fence.inside_point(-4.0, -4.0, -5.0) == (0.5, 0.5, -5.0)


def test_an_offset_fence_checks_every_edge_against_its_own_limit():
    fence = Fence(OFFSET)
    assert fence.check_target(-9.0, 24.0, -5.0) is None and fence.check_target(49.0, 6.0, -5.0) is None
    for north, east in [(-11.0, 10.0), (51.0, 10.0), (10.0, 4.0), (10.0, 26.0)]:
        assert fence.check_target(north, east, -5.0) is not None, (north, east)
    assert fence.breach(-12.0, 10.0, -5.0) == "south edge by 2.0 m"
    assert fence.breach(10.0, 3.0, -5.0) == "west edge by 2.0 m"
    assert fence.inside_point(-20.0, 0.0, -5.0) == (-9.5, 5.5, -5.0)


def test_the_fence_parameters_become_the_box_each_to_its_own_edge():
    params = ParamTable()
    for name, value in [("FENCE_N_MIN", -10.0), ("FENCE_N_MAX", 50.0), ("FENCE_E_MIN", 5.0), ("FENCE_E_MAX", 25.0)]:
        params.set(name, value)
    c = FenceConfig.from_params(params)
    assert (c.n_min, c.n_max, c.e_min, c.e_max) == (-10.0, 50.0, 5.0, 25.0)


def test_a_vehicle_with_a_long_fence_takes_targets_by_its_north_and_east_limits():
    """The same through the vehicle: FENCE_N_MAX and FENCE_E_MAX set live, guided targets checked against them."""
    v = airborne(3.0)
    v.params.set("FENCE_N_MAX", 60.0)
    v.params.set("FENCE_E_MAX", 20.0)
    assert v.set_position_target_local(50.0, 10.0, -3.0).ok  # north of 20 m, allowed by the 60 m north limit
    assert v.set_position_target_local(59.0, 19.0, -3.0).ok
    for north, east in [(10.0, 30.0), (10.0, 20.5), (60.5, 10.0)]:
        res = v.set_position_target_local(north, east, -3.0)
        assert not res.ok and res.reason.startswith("Fence: "), (north, east)
