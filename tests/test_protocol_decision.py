"""The DEBUG_FLOAT_ARRAY decision layout: round trip through real MAVLink 2 bytes, and rejects."""

from __future__ import annotations

import dataclasses

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

import math

from protocol.decision import N_FLOATS, Decision, Estimates, is_decision

DECISION = Decision(step=70_001, action=2, q=(1.5, -2.25, 3.125, 0.5), r_max=100.0, task=1, sigma=0.25,
                    episode=3, obs_mode=1, x_cell=38, y_cell=2, distance_bin=17, last_change=-1, prev_action=1,
                    north=38.5, east=2.5, range_m=17.25, found=4, time_usec=123_456_789)


def _wire(msg, sysid=253, compid=191):
    sender = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    buf = msg.pack(sender)
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    out = parser.parse_buffer(buf)
    assert out and len(out) == 1
    return out[0]


def test_round_trip_through_mavlink2_bytes():
    msg = _wire(DECISION.encode())
    assert msg.get_type() == "DEBUG_FLOAT_ARRAY" and is_decision(msg)
    assert msg.array_id == 70_001 % 65536
    assert Decision.from_message(msg) == DECISION  # the values above are exact in float32


def test_layout_indices_follow_the_interface_document():
    data = DECISION.to_floats()
    assert len(data) == N_FLOATS == 58
    assert data[:7] == [5.0, 1.0, 100.0, 0.25, 70_001.0, 3.0, 2.0]
    assert data[7:11] == [1.5, -2.25, 3.125, 0.5]
    assert data[11:21] == [1.0, 38.0, 2.0, 17.0, -1.0, 1.0, 38.5, 2.5, 17.25, 4.0]
    # No estimates carried; 48, 49: the step before of a history2 state (none: 0, -1).
    assert all(v == 0.0 for v in data[21:48]) and data[48:50] == [0.0, -1.0]
    # 50-55: the belief state's values (none outside the belief mode); 56, 57: no horizon given.
    assert all(v == 0.0 for v in data[50:])


BELIEF = dataclasses.replace(DECISION, obs_mode=3, belief=(97, 0, 2, 1, 12, 9))


def test_a_belief_state_travels_in_version_4():
    """The belief mode's six values sit in data[50:56], come back from the wire and are part of the state key."""
    data = BELIEF.to_floats()
    assert data[0] == 5.0 and data[11] == 3.0 and data[50:56] == [97.0, 0.0, 2.0, 1.0, 12.0, 9.0]
    assert all(v == 0.0 for v in data[56:])
    back = Decision.from_message(_wire(BELIEF.encode()))
    assert back == BELIEF and back.state.belief == (97, 0, 2, 1, 12, 9)
    assert back.state_key == (38, 2, 17, -1, 1, 97, 0, 2, 1, 12, 9)


def test_older_layouts_cannot_carry_a_belief_state():
    with pytest.raises(ValueError, match="version 3 has no belief state"):
        dataclasses.replace(BELIEF, version=3)
    with pytest.raises(ValueError, match="6 values"):
        dataclasses.replace(BELIEF, belief=(1, 2))


@pytest.mark.parametrize("index, value, match", [(50, 101.0, "belief shares"), (54, -1.0, "belief candidates"),
                                                 (55, 0.5, "whole number")])
def test_bad_belief_values_are_rejected(index, value, match):
    data = BELIEF.to_floats()
    data[index] = value
    with pytest.raises(ValueError, match=match):
        Decision.from_floats(data)


def test_state_key_paper_and_history_mode():
    assert DECISION.state_key == (38, 2, 17, -1, 1)
    assert dataclasses.replace(DECISION, obs_mode=0).state_key == (38, 2, 17)


def test_encode_with_a_connection_object():
    mav = mavlink2.MAVLink(None, srcSystem=253, srcComponent=191)
    assert Decision.from_message(_wire(DECISION.encode(mav))) == DECISION


def test_other_messages_are_not_decisions():
    other = mavlink2.MAVLink_debug_float_array_message(0, b"other", 0, [0.0] * 58)
    assert not is_decision(_wire(other))
    with pytest.raises(ValueError, match="not a decision"):
        Decision.from_message(_wire(other))
    assert not is_decision(_wire(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))


@pytest.mark.parametrize("index, value, match", [
    (0, 6.0, "layout version"),
    (48, 11.0, "change before"),
    (49, 4.0, "previous action before"),
    (45, 64.0, "flags"),
    (45, 16.0, "steps left is 0"),
    (56, -1.0, "seconds per move"),
    (56, float("nan"), "seconds per move"),
    (57, 2.5, "steps left"),
    (6, 4.0, "unknown action"),
    (6, 0.5, "whole number"),
    (8, float("nan"), "finite"),
    (2, 0.0, "R_M"),
    (1, 5.0, "task"),
])
def test_bad_payloads_are_rejected(index, value, match):
    data = DECISION.to_floats()
    data[index] = value
    msg = _wire(mavlink2.MAVLink_debug_float_array_message(0, b"xrl", 0, data))
    with pytest.raises(ValueError, match=match):
        Decision.from_message(msg)


def test_bad_decisions_cannot_be_built():
    with pytest.raises(ValueError, match="4 Q-values"):
        Decision(step=0, action=0, q=(1.0, 2.0), r_max=100.0)
    with pytest.raises(ValueError, match="unknown action"):
        Decision(step=0, action=7, q=(1.0,) * 4, r_max=100.0)


CARRIED = Estimates(rollout_success=(0.75, 0.5, 1.0, 0.0), rollout_steps=(12.0, 30.0, 1.0, math.nan),
                    rollout_spread=(0.125, 0.0, 0.0, 0.25), rollout_candidates=7, q_bounds=(-3.5, 42.0),
                    training_visits=19, memory=(0.25, 0.5, 0.75, 1.0), learned=(0.5, 0.5, 0.625, 0.125))


def test_carried_estimates_round_trip():
    """Version 2: every carried block comes back, and "no simulated find" stays NaN."""
    d = dataclasses.replace(DECISION, estimates=CARRIED, moves=40, moves_failed=3)
    back = Decision.from_message(_wire(d.encode()))
    assert back.estimates.rollout_success == CARRIED.rollout_success
    assert back.estimates.rollout_steps[:3] == (12.0, 30.0, 1.0) and math.isnan(back.estimates.rollout_steps[3])
    assert back.estimates.q_bounds == (-3.5, 42.0) and back.estimates.training_visits == 19
    assert back.estimates.memory == CARRIED.memory and back.estimates.learned == CARRIED.learned
    assert (back.moves, back.moves_failed) == (40, 3)
    data = d.to_floats()
    assert data[45] == 15.0 and data[21:25] == [0.75, 0.5, 1.0, 0.0] and data[28] == -1.0


def test_version_1_logs_still_decode_without_estimates():
    """A decision written by the first layout reads back with no carried estimates."""
    data = dataclasses.replace(DECISION, version=1).to_floats()
    assert data[0] == 1.0 and all(v == 0.0 for v in data[21:])
    old = Decision.from_floats(data)
    assert old.version == 1 and old.estimates == Estimates() and old.q == DECISION.q


def test_bad_carried_estimates_are_rejected():
    """Probabilities outside [0, 1] or inverted Q bounds are refused, on the wire and when built."""
    data = dataclasses.replace(DECISION, estimates=CARRIED).to_floats()
    data[22] = 1.5
    with pytest.raises(ValueError, match="rollout success"):
        Decision.from_floats(data)
    with pytest.raises(ValueError, match="Q bounds"):
        Estimates(q_bounds=(2.0, 1.0))
    with pytest.raises(ValueError, match="failed moves"):
        dataclasses.replace(DECISION, moves=2, moves_failed=3)


HORIZON = dataclasses.replace(DECISION, estimates=CARRIED, seconds_per_move=2.75, steps_left=23, budget_limited=True,
                              battery_limited=True)


def test_the_horizon_travels_in_version_5():
    """data[56] seconds per move, data[57] the horizon, flags 16 (step budget) and 32 (battery) beside the blocks'."""
    data = HORIZON.to_floats()
    assert data[0] == 5.0 and data[56:58] == [2.75, 23.0] and data[45] == 15.0 + 16.0 + 32.0
    back = Decision.from_message(_wire(HORIZON.encode()))
    assert back == HORIZON
    assert (back.seconds_per_move, back.steps_left, back.budget_limited, back.battery_limited) == (2.75, 23, True, True)
    assert back.estimates.rollout_success == CARRIED.rollout_success and back.estimates.memory == CARRIED.memory
    only_battery = dataclasses.replace(HORIZON, budget_limited=False)
    assert Decision.from_floats(only_battery.to_floats()).battery_limited
    assert not Decision.from_floats(only_battery.to_floats()).budget_limited


def test_a_version_4_decision_still_decodes_without_a_horizon():
    """A layout-4 message (data[56:58] reserved, flags below 16) reads back with the horizon fields at their defaults."""
    old = dataclasses.replace(DECISION, estimates=CARRIED, version=4)
    data = old.to_floats()
    assert data[0] == 4.0 and data[56:58] == [0.0, 0.0] and data[45] == 15.0
    back = Decision.from_message(_wire(mavlink2.MAVLink_debug_float_array_message(0, b"xrl", 0, data)))
    assert back.version == 4 and back.estimates.rollout_success == CARRIED.rollout_success
    assert (back.seconds_per_move, back.steps_left, back.budget_limited, back.battery_limited) == (0.0, 0, False, False)
    data[45] = 16.0 + 15.0  # flag 16 means nothing before version 5
    with pytest.raises(ValueError, match="0..15"):
        Decision.from_floats(data)
    with pytest.raises(ValueError, match="version 4 has no horizon"):
        dataclasses.replace(HORIZON, version=4)
    with pytest.raises(ValueError, match="steps left"):
        dataclasses.replace(HORIZON, steps_left=0)
