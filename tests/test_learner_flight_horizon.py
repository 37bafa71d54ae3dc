"""The horizon of a flight's estimates: the least of the episode's, the step budget's and the battery's steps."""

from __future__ import annotations

import math

import pytest

from learner.flight.horizon import (MIN_MOVES_MEASURED, VOLT_RESERVE_SHARE, BatteryReserve, Horizon, MoveCosts,
                                    battery_steps_left, horizon)


def test_the_nearest_limit_sets_the_horizon_and_is_named():
    assert horizon(150) == Horizon(150)
    assert horizon(150, budget_left=25) == Horizon(25, budget_limited=True)
    assert horizon(150, budget_left=25, battery_left=40) == Horizon(25, budget_limited=True)
    assert horizon(150, budget_left=25, battery_left=9) == Horizon(9, battery_limited=True)
    assert horizon(30, budget_left=25, battery_left=25) == Horizon(25, budget_limited=True, battery_limited=True)
    # a limit no nearer than the episode's leaves the horizon as it was, unflagged (the same flights as before)
    assert horizon(120, budget_left=120, battery_left=300) == Horizon(120)
    # a drained pack still looks one step ahead: the decision is the last before the failsafe
    assert horizon(150, battery_left=0) == Horizon(1, battery_limited=True)


def test_battery_steps_are_the_energy_above_the_reserve_over_the_energy_per_move():
    reserve = BatteryReserve(capacity_mah=1000.0, low_mah=900.0)
    costs = MoveCosts()
    for _ in range(MIN_MOVES_MEASURED - 1):
        costs.record(2.0, 6.0)
    assert battery_steps_left(reserve, 40.0, costs) is None  # too few moves measured to trust the mean
    costs.record(2.0, 6.0)
    costs.record(2.5, float("nan"))  # a move without a BATTERY_STATUS counts for time, not for energy
    assert costs.seconds_per_move == pytest.approx(8.5 / 4) and costs.mah_per_move == pytest.approx(6.0)
    assert battery_steps_left(reserve, 40.0, costs) == 10  # (1000 - 40 - 900) / 6 = 10.0
    assert battery_steps_left(reserve, 41.0, costs) == 9
    assert battery_steps_left(reserve, 960.0, costs) == 0  # past the reserve
    assert battery_steps_left(BatteryReserve(), 40.0, costs) is None  # capacity unknown: no battery limit
    assert battery_steps_left(reserve, math.nan, costs) is None  # no BATTERY_STATUS heard


def test_the_reserve_follows_the_failsafe_parameters():
    assert BatteryReserve.from_params({"BATT_CAPACITY": 3300.0, "BATT_LOW_MAH": 500.0}).reserve_mah == 500.0
    volt = BatteryReserve.from_params({"BATT_CAPACITY": 3300.0, "BATT_LOW_MAH": 0.0, "BATT_LOW_VOLT": 14.6})
    assert volt.reserve_mah == pytest.approx(VOLT_RESERVE_SHARE * 3300.0)
    both = BatteryReserve(capacity_mah=3300.0, low_mah=1000.0, low_volt=14.6)
    assert both.reserve_mah == 1000.0  # whichever trips first
    reports_only = BatteryReserve.from_params({"BATT_CAPACITY": 3300.0, "BATT_LOW_MAH": 500.0, "BATT_FS_LOW_ACT": 0})
    assert reports_only.reserve_mah == 0.0 and reports_only.above_reserve(300.0) == 3000.0
    assert math.isnan(BatteryReserve.from_params({}).above_reserve(100.0))  # a vehicle that did not answer
