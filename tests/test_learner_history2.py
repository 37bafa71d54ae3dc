"""The `history2` observation mode end to end: encoding, the builder's two steps, the wire, the station's
key, the batched engines, a real training and the explanation of one of its states.

(Also extended for history2, where they enumerate the modes: tests/test_learner_grid_env.py (Gymnasium's and
SB3's env checkers), tests/test_learner_batched_trainer.py (the batched trainer's grid step against the env),
tests/test_learner_rollouts.py (the numpy rollouts against the env), tests/test_learner_training_estimates.py and
tests/test_learner_pilot.py.)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cli_support import load_trained, run_in_process, train_small
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from flightsim.world import WorldConfig
from introspection.explainer import Explainer
from learner.task.grid_env import make_grid_env
from learner.task.observation import ObservationBuilder, encode, observation_space
from learner.estimates.rollouts import Drones, observe
from protocol.decision import LAYOUT_VERSION, Decision
from protocol.state import OBS_MODES, Discrete, key_width

CFG = WorldConfig()
# x, y, d, change -7 dm after "forward", and before it +10 dm after "left".
STATE = Discrete(39, 0, 28, -7, 2, 10, 0)


def test_the_mode_is_index_2_with_a_seven_number_key():
    assert OBS_MODES.index("history2") == 2 and key_width("history2") == 7
    assert STATE.key("history2") == (39, 0, 28, -7, 2, 10, 0)
    assert STATE.key("history") == (39, 0, 28, -7, 2) and STATE.key("paper") == (39, 0, 28)


def test_encoding_is_history_plus_the_step_before():
    obs = encode("history2", STATE, CFG)
    assert obs.dtype == np.float32 and obs.shape == (13,)
    assert obs.tolist() == pytest.approx([1.0, 0.0, 28 / 57, -0.7, 0, 0, 1, 0, 1.0, 1, 0, 0, 0])
    assert np.array_equal(obs[:8], encode("history", STATE, CFG))
    space = observation_space("history2", CFG)
    assert space.shape == (13,) and space.contains(obs)
    assert space.low.tolist() == [0, 0, 0, -1, 0, 0, 0, 0, -1, 0, 0, 0, 0] and space.high.tolist() == [1] * 13
    # No step before (the state after the first move): change 0 and an all-zero one-hot, as history before its first.
    assert encode("history2", Discrete(3, 4, 5, 6, 1), CFG)[8:].tolist() == [0.0] * 5


def test_the_builder_remembers_two_steps_and_forgets_them_on_reset():
    b = ObservationBuilder("history2", CFG)
    first = b.reset(10.5, 10.5, 5.0)
    assert first.shape == (13,) and not first[3:].any()
    o1 = b.step(2, 11.5, 10.5, 4.0, change_m=-0.72)
    assert o1[3] == pytest.approx(-0.7) and o1[4:8].tolist() == [0, 0, 1, 0] and not o1[8:].any()
    assert b.discrete == Discrete(11, 10, 4, -7, 2, 0, -1)
    o2 = b.step(1, 11.5, 11.5, 4.3, change_m=0.31)
    assert o2[3] == pytest.approx(0.3) and o2[4:8].tolist() == [0, 1, 0, 0]
    assert np.array_equal(o2[8:], o1[3:8])  # the step before is the previous step's (change, action)
    assert b.discrete == Discrete(11, 11, 4, 3, 1, -7, 2)
    o3 = b.step(0, 11.5, 10.5, 4.0, change_m=-0.3)
    assert np.array_equal(o3[8:], o2[3:8]) and b.discrete.key("history2") == (11, 10, 4, -3, 0, 3, 1)
    again = b.reset(20.5, 20.5, 3.0)
    assert not again[3:].any() and b.discrete == Discrete(20, 20, 3)
    # The history builder keeps one step of the same moves: history2's first eight numbers.
    h = ObservationBuilder("history", CFG)
    h.reset(10.5, 10.5, 5.0)
    for args in ((2, 11.5, 10.5, 4.0, -0.72), (1, 11.5, 11.5, 4.3, 0.31), (0, 11.5, 10.5, 4.0, -0.3)):
        last = h.step(*args)
    assert np.array_equal(last, o3[:8]) and (h.discrete.delta_before, h.discrete.prev_action_before) == (0, -1)


def test_the_environment_carries_each_step_into_the_next_observation():
    env = make_grid_env("non-episodic", "history2")
    obs, _ = env.reset(seed=11)
    assert env.observation_space.shape == (13,) and not obs[3:].any()
    for a in (1, 2, 2, 0, 3, 3, 1):
        nxt, *_ = env.step(a)
        assert np.array_equal(nxt[8:], obs[3:8]) and nxt[4 + a] == 1.0
        obs = nxt


def test_decision_round_trip_with_the_step_before():
    d = Decision(step=9, action=1, q=(1.5, 2.5, -0.5, 0.25), r_max=1.0, task=1, obs_mode=2, x_cell=39, y_cell=0,
                 distance_bin=28, last_change=-7, prev_action=2, last_change_before=10, prev_action_before=0,
                 north=39.5, east=0.5, range_m=28.25, time_usec=5_000)
    data = d.to_floats()
    assert data[0] == LAYOUT_VERSION and data[11] == 2.0 and data[48:50] == [10.0, 0.0]
    buf = mavlink2.MAVLink(None, srcSystem=253, srcComponent=191)
    msg = mavlink2.MAVLink(None).parse_buffer(d.encode().pack(buf))[0]
    back = Decision.from_message(msg)
    assert back == d and back.state == STATE and back.state_key == (39, 0, 28, -7, 2, 10, 0)
    for bad, match in ((11.0, "change before"), (-2.0, "previous action before"), (0.5, "whole number")):
        wrong = list(data)
        wrong[48 if bad != -2.0 else 49] = bad
        with pytest.raises(ValueError, match=match):
            Decision.from_floats(wrong)


def test_older_layouts_still_decode_without_the_step_before():
    """A version-2 history decision (written before history2) reads back with the defaults; data[48:]
    was reserved then, so whatever stands there is not read. Version 2 cannot carry a history2 state."""
    old = Decision(step=3, action=0, q=(1.0, 2.0, 3.0, 4.0), r_max=100.0, obs_mode=1, x_cell=5, y_cell=6,
                   distance_bin=7, last_change=-4, prev_action=3, version=2)
    data = old.to_floats()
    assert data[0] == 2.0 and all(v == 0.0 for v in data[48:])
    data[48], data[49] = 5.0, 2.0
    back = Decision.from_floats(data)
    assert back.version == 2 and (back.last_change_before, back.prev_action_before) == (0, -1)
    assert back.state == Discrete(5, 6, 7, -4, 3) and back.state_key == (5, 6, 7, -4, 3)
    data[11] = 2.0
    with pytest.raises(ValueError, match="no history2 state"):
        Decision.from_floats(data)
    with pytest.raises(ValueError, match="no history2 state"):
        dataclasses.replace(old, obs_mode=2)


def test_the_station_keys_each_history2_state_on_its_step_before():
    """The paper's per-state history: two decisions that differ only in the step before are two states in
    history2 mode (their Q-values are not normalised together) and one in history mode."""
    base = Decision(step=0, action=1, q=(0.0, 10.0, 5.0, 5.0), r_max=100.0, obs_mode=2, x_cell=4, y_cell=4,
                    distance_bin=9, last_change=-10, prev_action=1, last_change_before=3, prev_action_before=2)
    other = dataclasses.replace(base, step=1, q=(-50.0, 50.0, 0.0, 0.0), last_change_before=-3)
    ex = Explainer(method="paper")
    first = ex.explain(base).probabilities
    ex.explain(other)
    tracker = ex.paper.tracker(base)
    assert len(tracker) == 2 and tracker.bounds((4, 4, 9, -10, 1, 3, 2)) == (0.0, 10.0)
    assert tracker.bounds((4, 4, 9, -10, 1, -3, 2)) == (-50.0, 50.0)
    # Seen again, the first state is normalised over its own history only (with other's it would read lower).
    assert ex.explain(dataclasses.replace(base, step=2)).probabilities == pytest.approx(first)
    h = Explainer(method="paper")
    for dec in (base, other):  # history mode: the step before is not part of the state
        h.explain(dataclasses.replace(dec, obs_mode=1, last_change_before=0, prev_action_before=-1))
    assert len(h.paper.tracker(dataclasses.replace(base, obs_mode=1))) == 1


def test_a_drone_batch_observes_and_moves_as_the_builder():
    """learner.estimates.rollouts' state of one drone (what the pilot and `xdrone explain` build) encodes as `encode`."""
    assert np.array_equal(observe(Drones.at(STATE, 28.0), "history2", CFG)[0], encode("history2", STATE, CFG))
    d = Drones.at(STATE, 28.0)
    d.mailbox[:] = (10.5, 10.5)
    from learner.estimates.rollouts import move

    move(d, np.array([3]), CFG, "history2")
    assert (int(d.prev[0]), int(d.prev_before[0]), int(d.delta_before[0])) == (3, 2, -7)
    assert (int(d.take(np.array([0, 0])).delta_before[1])) == -7


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """`xdrone train --obs history2` with the batched trainer, 2000 steps: the real command."""
    return train_small(tmp_path_factory.mktemp("h2") / "agent", "--task", "non-episodic", "--obs", "history2",
                       "--reward", "non-episodic-away")


@pytest.mark.slow
def test_training_gives_a_model_the_loader_reads_as_history2(trained):
    from learner.experiments.finds import finds_per_1000

    agent, est = load_trained(trained, "non-episodic", "history2", 13)
    assert all(len(k) == 7 for k in est.keys)
    assert any(k[5:] != (0, -1) for k in est.keys)  # the step before was recorded
    # The batched finds are the Gymnasium env's, greedy step for step.
    env = make_grid_env("non-episodic", "history2")
    for seed, count in zip((0, 4), finds_per_1000(agent.model, "history2", seeds=(0, 4), steps=300)):
        obs, _ = env.reset(seed=seed)
        for _ in range(300):
            obs, _, _, _, info = env.step(int(agent.model.predict(obs, deterministic=True)[0]))
        assert info["finds"] == count


@pytest.mark.slow
def test_explain_takes_the_step_before(trained):
    args = ["explain", "--model", str(trained), "--x", "4", "--y", "30", "--distance", "12", "--delta", "-6",
            "--prev", "forward", "--delta-before", "4", "--prev-before", "left"]
    res = run_in_process(*args)  # in this process: three subprocesses cost 15 s of imports
    assert res.returncode == 0, res.stderr
    assert "history2 observation" in res.stdout and res.stdout.count(" P = ") == 4
    assert "last range change before +4 dm, previous action before left" in res.stdout
    bad = run_in_process(*args[:-4], "--delta-before", "12")
    assert bad.returncode == 2 and "--delta-before" in bad.stderr
    # The method path (the decision the pilot would send, round-tripped) explains it too.
    res = run_in_process(*args, "--method", "rollout")
    assert res.returncode == 0, res.stderr


@pytest.mark.slow
def test_fidelity_audits_a_history2_model(trained, tmp_path):
    from learner.estimates.fidelity import FidelitySettings, run_fidelity
    from learner.dqn.model_io import load_agent

    agent = load_agent(trained)
    doc = run_fidelity(agent.model, trained, "non-episodic", "history2", FidelitySettings(states=30), tmp_path,
                       figures=False)
    assert doc["obs_mode"] == "history2" and doc["test_states"] == 60
    assert 0.0 <= doc["methods"]["rollout"]["brier"] <= 1.0


def test_reproduce_and_train_accept_the_mode():
    res = run_in_process("reproduce", "--obs", "history,history2,pixels")
    assert res.returncode == 2 and "unknown observation mode 'pixels'" in res.stderr and "history2" in res.stderr


def test_sb3_training_records_history2_keys(tmp_path):
    """The SB3 trainer's path (train_agent, its probes and estimates recorder) in history2 mode."""
    from learner.dqn.train import train_agent
    from learner.dqn.training_estimates import TrainingEstimates

    res = train_agent("non-episodic", "history2", 0, tmp_path / "sb3", steps=400, reward="non-episodic-away")
    est = TrainingEstimates.load(res.model_path.parent)
    assert est.mode == "history2" and {len(k) for k in est.keys} == {7}


@pytest.mark.slow
def test_the_pilot_flies_history2_and_its_decisions_carry_the_step_before(trained):
    """The flight backend (JSBSim vehicle over MAVLink, held in lockstep) with the trained history2 model and the
    carried estimates: every decision's state is the two moves flown before it, and survives the wire."""
    from lockstep_support import fly_held

    decisions = fly_held(trained, "non-episodic", "history2", 4, (20, 20), "--respawn", "--mailboxes",
                         "30.5,30.5;5.5,5.5", "--range-noise", "0", "--gps-noise", "0")
    assert len(decisions) == 4 and {d.obs_mode for d in decisions} == {2}
    actions = [d.action for d in decisions]
    assert [d.prev_action for d in decisions] == [-1, *actions[:3]]
    assert [d.prev_action_before for d in decisions] == [-1, -1, *actions[:2]]
    assert [d.last_change_before for d in decisions[2:]] == [d.last_change for d in decisions[1:3]]
    assert all(d.estimates.rollout_success is not None and d.estimates.memory is not None for d in decisions)
    for d in decisions:
        assert Decision.from_floats(d.to_floats(), d.time_usec).state == d.state
