"""The fence under attack (short version: 500 targets; bench/faults_fence.py sends 10 000).

A real `xdrone vehicle --speedup max` in wind and gusts takes random and adversarial GUIDED targets over
UDP (tests/faults_attack.py: every frame, NaN and infinite fields, ignore-masks, just outside, bursts in
and out). The TRUE position (SIM_STATE) never leaves the fence by more than FENCE_MARGIN, no setpoint the
vehicle reports lies outside the box by more than its target tolerance, and afterwards the vehicle is
still armed, in GUIDED and flies a valid target.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink import mavutil

from faults_attack import TARGET_TOLERANCE_M, attack_targets, fence_attack
from faults_support import MODES, Autotest

M = mavutil.mavlink
FENCE_MARGIN_M = 1.0


def attacked_vehicle(n: int, seed: int, speed: float, from_deg: float, gust: float,
                     params: dict | None = None) -> tuple[Autotest, dict]:
    """A vehicle in wind, airborne, after `n` attack targets (the caller closes it)."""
    at = Autotest("--wind-speed", f"{speed:g}", "--wind-dir", f"{from_deg:g}", "--wind-gust", f"{gust:g}",
                  "--sensor-seed", str(seed), "--stream-cap", "5000")
    at.set_param("SR_BUDGET_BPS", 0)  # SIM_STATE and setpoints at simulated rates on this link
    at.set_param("SIM_BATT_CAP_AH", 0)  # the attack outlasts a pack: the battery is not what is tested here
    for name, value in (params or {}).items():
        at.set_param(name, value)
    at.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 1e5)
    at.watch_truth()
    at.takeoff(5.0)
    targets = attack_targets(n, np.random.default_rng(seed), at.geo, at.geo.alt_m)
    return at, fence_attack(at, targets)


@pytest.mark.slow
def test_the_fence_holds_under_500_adversarial_targets_in_wind():
    at, result = attacked_vehicle(500, seed=1, speed=6.0, from_deg=300.0, gust=2.0)
    try:
        assert result["true_excursion_m"] < FENCE_MARGIN_M, result
        assert result["setpoint_excursion_m"] <= TARGET_TOLERANCE_M + 1e-3, result
        assert result["lowest_alt_m"] > 0.5, result  # targets in the ground are refused (GUID_ALT_MIN)
        assert result["refusals"] > 50 and set(result["by_kind"]) >= {"inside", "just_outside", "wild", "bad_frame"}
        # alive and flying: armed, GUIDED, and a valid target is still obeyed
        hb = at.wait_message("HEARTBEAT")
        assert hb.custom_mode == MODES["GUIDED"] and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        at.goto(20.0, 20.0, -5.0, tolerance=0.3)
        at.delay_sim(2.0)
        n, e, d = at.truth
        assert math.dist((n, e, d), (20.0, 20.0, -5.0)) < 0.5
    finally:
        at.close()


def test_targets_in_or_near_the_ground_are_refused():
    """The attack found the drone on the ground after targets at or below it: GUID_ALT_MIN refuses them."""
    from flight_support import airborne

    v = airborne(5.0)
    assert v.set_position_target_local(10.0, 10.0, -5.0).ok
    for down in (2.0, 0.0, -0.5):  # below the ground, on it, half a metre up
        res = v.set_position_target_local(12.0, 12.0, down)
        assert not res.ok and res.reason == f"Guided: altitude {-down:.1f} m is below GUID_ALT_MIN 1 m"
    lat, lon, _ = v.geo.to_lla(12.0, 12.0, 0.0)
    assert not v.set_position_target_global(lat, lon, 0.3).ok  # relative altitude
    assert not v.set_position_target_global(lat, lon, v.home.alt_msl_m - 1.0, relative_alt=False).ok  # MSL
    v.run_for(0.1)
    assert v.position_target[:3] == pytest.approx((10.0, 10.0, -5.0))  # the previous target kept
    assert v.set_position_target_local(12.0, 12.0, -1.0).ok  # the floor itself is allowed
    v.params.set("GUID_ALT_MIN", 0)
    assert v.set_position_target_local(12.0, 12.0, -0.5).ok and not v.set_position_target_local(12, 12, 0.5).ok


def test_a_retarget_while_decelerating_to_the_fence_line_does_not_carry_the_drone_out():
    """The attack's find: braking for a new target stopped up to 0.45 m past a target on the fence line.

    Flying 20 m east to a target 0.25 m outside the east edge (accepted: the target tolerance), a new
    target inside arrives while the move decelerates. Braking at once stopped 0.72 m outside in still
    air (0.26 m is what the move itself overshoots by); GUIDED now holds the new target back until
    braking would stop inside.
    """
    from autopilot.vehicle import VehicleConfig
    from flight_support import airborne

    v = airborne(5.0, VehicleConfig(start_ne=(20.0, 20.0)))
    assert v.set_position_target_local(20.0, 40.25, -5.0).ok
    v.run_for(4.8)  # decelerating towards the edge
    assert v.set_position_target_local(20.0, 30.0, -5.0).ok
    worst = 0.0
    for _ in range(120):
        v.run_for(0.05)
        worst = max(worst, v.true_position_ned()[1] - 40.0)
    assert worst < 0.35, worst
    assert v.position_target[1] == pytest.approx(30.0)  # and the new target was taken


def test_a_vehicle_at_rest_outside_a_shrunk_fence_still_takes_targets():
    """The hold-back applies only while moving: at rest with the fence moved under it, a target is taken."""
    from flight_support import airborne

    v = airborne(5.0)
    v.params.set_many({"FENCE_ACTION": 0, "FENCE_E_MIN": 2.0})  # report only; the vehicle is now 2 m outside
    v.run_for(2.0)
    assert v.set_position_target_local(3.0, 3.0, -5.0).ok
    v.run_for(0.1)
    assert v.position_target[:2] == pytest.approx((3.0, 3.0))
