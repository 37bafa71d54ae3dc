"""The `belief` observation mode: the filter, its encoding, the wire, the station's key, training, explaining and
flying with it.

(Also extended for belief, where they enumerate the modes: tests/test_learner_rollouts.py (the numpy rollouts against the
env), tests/test_learner_grid_env.py (the env checkers) and tests/test_protocol_decision.py (the decision layout).)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cli_support import load_trained, run_in_process, train_small

from flightsim.world import WorldConfig
from introspection.explainer import Explainer
from learner.task import belief
from learner.task.grid_env import make_grid_env
from learner.task.observation import ObservationBuilder, encode, observation_space
from learner.estimates.rollouts import Drones, observe
from protocol.decision import Decision
from protocol.state import BELIEF_FIELDS, OBS_MODES, Discrete, key_width

CFG = WorldConfig()


def _cell_index(cell) -> int:
    return int(cell[0]) * CFG.cells + int(cell[1])


def _mailbox_index(env) -> int:
    return _cell_index([int(v // CFG.cell) for v in env.backend.world.mailbox])


def test_the_mode_is_index_3_with_an_eleven_number_key():
    assert OBS_MODES.index("belief") == 3 and key_width("belief") == 11 and len(BELIEF_FIELDS) == 6
    s = Discrete(5, 6, 7, -3, 1, belief=(10, 20, 30, 40, 50, 9))
    assert s.key("belief") == (5, 6, 7, -3, 1, 10, 20, 30, 40, 50, 9)
    assert s.key("history") == (5, 6, 7, -3, 1) and s.seen_in("history").belief == ()
    assert Discrete.from_key(s.key("belief"), "belief") == s


def test_one_reading_in_the_corner_leaves_three_cells():
    """At cell (0, 0) a range of 1 m (bin 1) allows (0, 1), (1, 0) and (1, 1) (1.41 m rounds to 1): two of the three
    lie to the right, two forward, none left or backward; mean Manhattan distance 4/3, rounded to 1."""
    viol = belief.start(np.array([[0, 0]]), np.array([1]), CFG)
    possible = set(np.flatnonzero(viol[0] == viol[0].min()))
    assert possible == {_cell_index((0, 1)), _cell_index((1, 0)), _cell_index((1, 1))}
    assert belief.belief_values(viol, (0, 0), CFG) == (0, 67, 67, 0, 3, 1)


def test_the_next_reading_narrows_it_down_and_the_cell_flown_to_is_ruled_out():
    viol = belief.start(np.array([[0, 0]]), np.array([1]), CFG)
    # Forward to (1, 0): from there (1, 1) is 1 m away (bin 1, change 1 - 1.414 = -4 dm), (0, 1) is 1.41 m (bin 1,
    # change +4 dm). A reading of bin 1 and -4 dm leaves only (1, 1); (1, 0) is where the drone now stands.
    belief.update(viol, np.array([[0, 0]]), np.array([[1, 0]]), np.array([1]), np.array([-4]), CFG)
    assert set(np.flatnonzero(viol[0] == viol[0].min())) == {_cell_index((1, 1))}
    assert viol[0, _cell_index((1, 0))] == belief.RULED_OUT
    assert belief.belief_values(viol, (1, 0), CFG) == (0, 100, 0, 0, 1, 1)


def test_a_contradicting_reading_costs_a_count_instead_of_ruling_the_mailbox_out():
    """Under flight noise one reading may come out a bin off: the cells with the fewest contradictions are the
    belief, so the mailbox is still possible when every cell contradicts something."""
    viol = belief.start(np.array([[20, 20]]), np.array([5]), CFG)
    true = _cell_index((25, 20))
    assert viol[0, true] == 0
    # A reading of bin 6 (one off) from the same cell: now every cell has at least one contradiction.
    belief.update(viol, np.array([[20, 20]]), np.array([[20, 20]]), np.array([6]), np.array([0]), CFG)
    assert viol[0].min() == 1 and viol[0, true] == 1
    assert belief.features(viol, np.array([[20, 20]]), CFG)[0, 4] > 0


@pytest.mark.parametrize("task", ["episodic", "non-episodic"])
def test_on_the_exact_grid_the_mailbox_is_always_possible_and_a_replay_of_the_readings_agrees(task: str):
    """Random flights (border refusals and, non-episodic, finds and respawns included): the filter never rules the
    true mailbox out, the belief narrows, and replaying the readings since the last find gives the same counts."""
    rng = np.random.default_rng(3)
    env = make_grid_env(task, "belief", max_episode_steps=400)
    finds, narrowest = 0, CFG.cells ** 2
    for seed in range(6):
        env.reset(seed=seed)
        readings = [(*env.backend.position, env.backend.range)]
        for _ in range(400):
            # Towards the largest share most of the time, so that the flights find mailboxes.
            obs = env.builder.observation()
            a = int(np.argmax(obs[8:12])) if rng.random() < 0.7 else int(rng.integers(4))
            _, _, term, trunc, info = env.step(a)
            if info["found"]:
                finds += 1
                if term:
                    break
                readings = []
            readings.append((*env.backend.position, env.backend.range))
            counts = env.builder.belief[0]
            assert counts[_mailbox_index(env)] == counts.min() == 0
            assert np.array_equal(belief.from_readings(np.array(readings), CFG), counts)
            assert env.builder.discrete.belief == belief.belief_values(counts, env.backend.cell, CFG)
            narrowest = min(narrowest, env.builder.discrete.belief[4])
            if trunc:
                break
    assert finds >= 3 and narrowest == 1


def test_encoding_is_history_plus_the_six_belief_inputs():
    s = Discrete(39, 0, 28, -7, 2, belief=(25, 50, 100, 0, 40, 19))
    obs = encode("belief", s, CFG)
    assert obs.dtype == np.float32 and obs.shape == (14,)
    assert np.array_equal(obs[:8], encode("history", s, CFG))
    assert obs[8:].tolist() == pytest.approx([0.25, 0.5, 1.0, 0.0, np.log(40) / np.log(1600), 19 / 78])
    space = observation_space("belief", CFG)
    assert space.shape == (14,) and space.contains(obs)
    # The batched encoder gives the same bits, given the filter's counts behind the state.
    b = ObservationBuilder("belief", CFG)
    first = b.reset(10.5, 10.5, 5.0)
    assert np.array_equal(observe(Drones.at(b.discrete, 5.0, b.belief), "belief", CFG)[0], first)
    assert np.array_equal(observe(Drones.at(b.discrete, 5.0), "belief", CFG)[0], first)  # started from the reading


def test_the_station_keys_each_belief_state_on_its_belief():
    """Two decisions that differ only in the belief are two states of the paper's per-state normalisation."""
    base = Decision(step=0, action=1, q=(0.0, 10.0, 5.0, 5.0), r_max=100.0, obs_mode=3, x_cell=4, y_cell=4,
                    distance_bin=9, last_change=-10, prev_action=1, belief=(10, 60, 20, 10, 30, 9))
    other = dataclasses.replace(base, step=1, q=(-50.0, 50.0, 0.0, 0.0), belief=(10, 60, 20, 10, 29, 9))
    ex = Explainer(method="paper")
    ex.explain(Decision.from_floats(base.to_floats()))
    ex.explain(Decision.from_floats(other.to_floats()))
    tracker = ex.paper.tracker(base)
    assert len(tracker) == 2 and tracker.bounds(base.state_key) == (0.0, 10.0)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """`xdrone train --obs belief` with the batched trainer (which steps belief envs themselves), 2000 steps."""
    return train_small(tmp_path_factory.mktemp("belief") / "agent", "--task", "episodic", "--obs", "belief")


@pytest.mark.slow
def test_training_gives_a_model_the_loader_reads_as_belief(trained):
    _, est = load_trained(trained, "episodic", "belief", 14)
    assert {len(k) for k in est.keys} == {11}
    assert len({k[9] for k in est.keys}) > 10  # the candidate counts were recorded, not a constant


def test_sb3_training_records_belief_keys(tmp_path):
    from learner.dqn.train import train_agent
    from learner.dqn.training_estimates import TrainingEstimates

    res = train_agent("episodic", "belief", 0, tmp_path / "sb3", steps=400)
    est = TrainingEstimates.load(res.model_path.parent)
    assert est.mode == "belief" and {len(k) for k in est.keys} == {11}


@pytest.mark.slow
def test_explain_gives_the_belief_of_the_reading(trained):
    args = ["explain", "--model", str(trained), "--x", "0", "--y", "0", "--distance", "1", "--delta", "-4",
            "--prev", "forward"]
    res = run_in_process(*args)
    assert res.returncode == 0, res.stderr
    assert "belief observation" in res.stdout and res.stdout.count(" P = ") == 4
    assert "belief from this one reading: 3 cells possible, about 1 moves away" in res.stdout
    res = run_in_process(*args, "--method", "rollout")
    assert res.returncode == 0, res.stderr


@pytest.mark.slow
def test_fidelity_audits_a_belief_model(trained, tmp_path):
    from learner.estimates.fidelity import FidelitySettings, run_fidelity
    from learner.dqn.model_io import load_agent

    agent = load_agent(trained)
    doc = run_fidelity(agent.model, trained, "episodic", "belief", FidelitySettings(states=30), tmp_path, figures=False)
    assert doc["obs_mode"] == "belief" and doc["test_states"] == 60
    assert 0.0 <= doc["methods"]["rollout"]["brier"] <= 1.0


@pytest.mark.slow
def test_the_pilot_flies_belief_and_its_decisions_carry_the_filter_of_the_flown_readings(trained):
    """The flight backend (JSBSim vehicle over MAVLink, held in lockstep): every decision carries the likelihood belief
    that the readings flown so far give with the noise learnt so far (replayed from the decisions' own positions and
    ranges and the flight log's noise), and survives the wire; the noise starts from the prior and is then learnt."""
    from lockstep_support import fly_held_log
    from protocol.mailbox_posterior import RANGE_SIGMA_M

    log = fly_held_log(trained, "episodic", "belief", 4, (20, 20), "--mailboxes", "26.5,24.5", "--range-noise", "0",
                       "--gps-noise", "0")
    decisions = [rec.decision for rec in log.steps]
    noises = [rec.belief_noise for rec in log.steps]
    assert len(decisions) == 4 and {d.obs_mode for d in decisions} == {3}
    # one reading says nothing of the noise (the prior's mean, about RANGE_SIGMA_M); four from an exact sensor do
    assert noises[0] > RANGE_SIGMA_M and noises[-1] < RANGE_SIGMA_M / 2, noises
    for i, d in enumerate(decisions):
        readings = np.array([(e.north, e.east, e.range_m) for e in decisions[:i + 1]])
        squares = belief.gaussian_from_readings(readings, CFG)[None, :]
        assert d.belief == belief.belief_values(belief.gaussian_possible(squares, noises[i]), (d.x_cell, d.y_cell), CFG)
        assert Decision.from_floats(d.to_floats(), d.time_usec).state == d.state
    assert decisions[-1].belief[4] < decisions[0].belief[4]  # the flown readings narrowed it
    assert all(d.estimates.rollout_success is not None for d in decisions)
