"""Issue 9, defect 1 (the margin part): a move along the fence's edge from an estimate just outside it is not refused."""

from __future__ import annotations

import pytest

from autopilot.safety.fence import TARGET_TOLERANCE_M, Fence, FenceConfig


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
