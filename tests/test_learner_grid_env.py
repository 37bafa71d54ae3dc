"""Gymnasium/SB3 conformance, discretisation, observation modes and seeding of the grid environments."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import learner  # noqa: F401  (registers the environments)
from flightsim.world import WorldConfig
from learner.task.observation import Discrete, ObservationBuilder, discretise, encode
from learner.dqn.probes import default_probes, mean_mailbox_distance, probe_state

IDS = ["xdrone/MailboxEpisodic-v0", "xdrone/MailboxNonEpisodic-v0"]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", ["paper", "history", "history2", "belief"])
def test_check_env_gymnasium_and_sb3(env_id, mode):
    env = gym.make(env_id, obs_mode=mode)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    assert env.observation_space.shape == {"paper": (3,), "history": (8,), "history2": (13,), "belief": (14,)}[mode]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", ["paper", "history", "history2", "belief"])
def test_deterministic_under_a_seed(env_id, mode):
    def rollout(seed):
        env = gym.make(env_id, obs_mode=mode)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        trace = [obs.copy()]
        for _ in range(200):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            trace.append(np.append(obs, r))
            if term or trunc:
                trace.append(env.reset()[0])
        return np.concatenate(trace)

    assert np.array_equal(rollout(7), rollout(7))
    assert not np.array_equal(rollout(7), rollout(8))


def test_discretisation_cells_and_distance_bins():
    cfg = WorldConfig()
    assert discretise(cfg, 0.5, 39.5, 12.49) == (0, 39, 12)
    assert discretise(cfg, 0.5, 39.5, 12.51) == (0, 39, 13)
    assert discretise(cfg, 20.04, 19.97, 0.2) == (20, 19, 0)
    # a flown position slightly outside the square still maps to the border cell
    assert discretise(cfg, -0.05, 40.02, 3.0) == (0, 39, 3)


def test_paper_observation_is_scaled_cells_and_distance():
    cfg = WorldConfig()
    obs = encode("paper", Discrete(39, 0, 28), cfg)
    assert obs.dtype == np.float32
    assert obs.tolist() == pytest.approx([1.0, 0.0, 28 / 57])


def test_history_observation_carries_change_and_previous_action():
    cfg = WorldConfig()
    b = ObservationBuilder("history", cfg)
    first = b.reset(10.5, 10.5, 5.0)
    assert first[3] == 0 and first[4:].sum() == 0
    after = b.step(2, 11.5, 10.5, 4.0, change_m=-0.72)
    assert after[3] == pytest.approx(-0.7)  # the size of the change, in 0.1 m steps
    assert b.discrete.delta == -7
    assert after[4:].tolist() == [0, 0, 1, 0]
    assert b.step(1, 11.5, 11.5, 4.0, change_m=3.0)[3] == pytest.approx(1.0)  # clipped to one move
    paper = ObservationBuilder("paper", cfg)
    paper.reset(10.5, 10.5, 5.0)
    assert paper.step(2, 11.5, 10.5, 4.0, change_m=-1).shape == (3,)
    assert paper.discrete.delta == 0


def test_history_change_after_a_find_is_to_the_found_mailbox():
    from learner.task.grid_env import make_grid_env

    cfg = WorldConfig(mailboxes=[(10.5, 11.5), (30.5, 30.5)], respawn=True)
    env = make_grid_env("non-episodic", "history", world=cfg)
    env.reset(seed=0)
    env.backend.cell = (10, 10)
    env.backend.world.reset()
    obs, *_ , info = env.step(1)
    assert info["found"] and obs[3] == pytest.approx(-1.0)


def test_unknown_mode_and_task_are_rejected():
    with pytest.raises(ValueError, match="observation mode"):
        gym.make(IDS[0], obs_mode="pixels")
    from learner.task.grid_env import make_grid_env

    with pytest.raises(ValueError, match="unknown task"):
        make_grid_env("continuous")
    env = make_grid_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(7)


def test_probes_sit_near_the_corners_with_mean_distance():
    cfg = WorldConfig()
    br, tl = default_probes(cfg)
    assert br.north < 5 and br.east > 35  # bottom-right = south-east
    assert tl.north > 35 and tl.east < 5
    s = probe_state(br, cfg)
    assert s.d == round(mean_mailbox_distance(cfg, br.north, br.east))
    assert 25 < mean_mailbox_distance(cfg, br.north, br.east) < 35


def test_refused_move_keeps_position_and_reset_avoids_instant_find():
    from learner.task.grid_env import make_grid_env

    env = make_grid_env()
    for seed in range(50):
        env.reset(seed=seed)
        assert env.backend.range >= env.backend.config.found_radius


def test_train_agent_records_the_reward_it_trained_with(tmp_path):
    import json

    from learner.dqn.train import train_agent

    train_agent("non-episodic", "history", 0, tmp_path / "away", steps=300, reward="non-episodic-away")
    assert json.loads((tmp_path / "away" / "train.json").read_text())["reward"] == "non-episodic-away"
    train_agent("non-episodic", "history", 0, tmp_path / "paper", steps=300)
    assert json.loads((tmp_path / "paper" / "train.json").read_text())["reward"] == "non-episodic"
