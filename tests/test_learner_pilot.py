"""The pilot's one record per decision: the Decision built from the observation, Q-values and vehicle state."""

from __future__ import annotations

import numpy as np
import pytest

from flightsim.grid import GridWorld
from flightsim.world import WorldConfig
from learner.flight.horizon import Horizon
from learner.flight.pilot import FlightLog, StepRecord, make_decision
from learner.dqn.probes import QLOG_HEADER
from learner.task.search_env import MailboxSearchEnv
from mavclient.vehicle_link import VehicleState
from protocol.actions import ACTIONS, P_COLUMNS, Q_COLUMNS
from protocol.decision import Decision
from protocol.state import OBS_MODES


@pytest.mark.parametrize("mode", ["history", "history2"])
def test_decision_from_observation_q_values_and_vehicle_state(mode):
    env = MailboxSearchEnv(GridWorld(WorldConfig(respawn=True)), "non-episodic", mode)
    env.reset(seed=3)
    env.step(1)
    env.step(2)
    q = np.array([1.0, 3.0, 2.0, -1.0], dtype=np.float32)
    vehicle = VehicleState(time_s=12.5, north=20.4, east=7.6, range_m=9.25)
    d = make_decision(env, q, vehicle, step=7, episode=2, found=1)
    s = env.builder.discrete
    assert (d.action, d.q, d.step, d.episode, d.found) == (1, (1.0, 3.0, 2.0, -1.0), 7, 2, 1)
    assert (d.task_name, d.obs_mode, d.r_max) == ("non-episodic", OBS_MODES.index(mode), env.r_max)
    assert d.state == s and d.state_key == s.key(mode)
    # history2: the decision carries the step before (the first move, right)
    assert (d.prev_action, d.prev_action_before) == ((2, 1) if mode == "history2" else (2, -1))
    assert (d.north, d.east, d.range_m, d.time_usec) == (20.4, 7.6, 9.25, 12_500_000)
    # what goes on the wire decodes to the same decision (floats as float32)
    wire = Decision.from_floats(d.to_floats(), d.time_usec)
    assert wire.state_key == d.state_key and wire.action == d.action and wire.state == s
    # the horizon and the measured seconds per move travel with it (layout 5)
    assert (d.steps_left, d.seconds_per_move, d.budget_limited, d.battery_limited) == (0, 0.0, False, False)
    limited = make_decision(env, q, vehicle, step=7, episode=2, found=1, limit=Horizon(9, battery_limited=True),
                            seconds_per_move=2.5)
    back = Decision.from_floats(limited.to_floats(), limited.time_usec)
    assert (back.steps_left, back.seconds_per_move, back.budget_limited, back.battery_limited) == (9, 2.5, False, True)


def test_step_record_is_the_decision_plus_what_the_move_did():
    d = Decision(step=4, action=3, q=(0.5, 0.25, 0.125, 1.0), r_max=100.0, episode=1)
    rec = StepRecord(d, reward=-1.1, refused=False, found=False, north=3.5, east=4.5, range_m=2.0, time_s=9.0,
                     belief_noise=0.4)
    assert (rec.step, rec.episode, rec.action) == (4, 1, 3)  # the decision's own step number, from 0
    log = FlightLog("episodic", "paper", steps=[rec])
    assert log.as_dict()["steps"] == [{"step": 4, "episode": 1, "action": 3, "q": [0.5, 0.25, 0.125, 1.0],
                                       "north": 3.5, "east": 4.5, "range_m": 2.0, "reward": -1.1,
                                       "refused": False, "found": False, "time_s": 9.0, "belief_noise": 0.4}]


def test_per_action_columns_come_from_the_action_list():
    assert Q_COLUMNS == tuple(f"q_{a}" for a in ACTIONS) == ("q_left", "q_right", "q_forward", "q_backward")
    assert P_COLUMNS == ("p_left", "p_right", "p_forward", "p_backward")
    assert QLOG_HEADER == ("step", "episode", "probe", *Q_COLUMNS)
