"""The lean greedy-action path of DQNMlpPolicy chooses exactly what SB3's own predict chooses."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import DQN
from stable_baselines3.dqn.policies import DQNPolicy

from learner.task.grid_env import make_grid_env
from learner.policy import DQNMlpPolicy


@pytest.fixture(scope="module")
def model():
    env = make_grid_env("episodic", "history")
    m = DQN(DQNMlpPolicy, env, learning_starts=200, seed=3, device="cpu", verbose=0)
    m.learn(1_200)  # a few hundred gradient steps, so the weights are no longer the initial ones
    return m


def _sb3_predict(model, obs):
    return DQNPolicy.predict(model.policy, obs, deterministic=True)[0]


def test_fast_path_matches_sb3_on_single_and_batched_observations(model):
    rng = np.random.default_rng(0)
    batch = rng.random((500, *model.observation_space.shape), dtype=np.float32)
    fast = model.policy.predict(batch, deterministic=True)[0]
    assert fast.shape == (500,)
    np.testing.assert_array_equal(fast, _sb3_predict(model, batch))
    for obs in batch[:50]:
        a = model.policy.predict(obs, deterministic=True)[0]
        assert a.shape == () and int(a) == int(_sb3_predict(model, obs))
    # the actions really vary, so agreement is not trivial
    assert len(set(fast.tolist())) > 1


def test_fast_path_follows_weight_updates_and_loaded_parameters(model, tmp_path):
    obs = np.random.default_rng(1).random((300, *model.observation_space.shape), dtype=np.float32)
    before = model.policy.predict(obs)[0]
    model.learn(800, reset_num_timesteps=False)  # in-place optimiser updates
    np.testing.assert_array_equal(model.policy.predict(obs)[0], _sb3_predict(model, obs))
    other = DQN(DQNMlpPolicy, make_grid_env("episodic", "history"), seed=99, device="cpu")
    other.policy.predict(obs)  # caches its own weights, then they are replaced by load
    model.save(tmp_path / "m.zip")
    other.set_parameters(str(tmp_path / "m.zip"))
    np.testing.assert_array_equal(other.policy.predict(obs)[0], _sb3_predict(model, obs))
    assert before.shape == obs.shape[:1]


def test_non_float_input_goes_through_sb3(model):
    obs = np.zeros(model.observation_space.shape, dtype=np.int64)
    assert int(model.policy.predict(obs)[0]) == int(_sb3_predict(model, obs.astype(np.float32)))


def test_training_mode_flags_follow_every_switch(model):
    policy = model.policy
    for mode in (True, False, False, True, False):
        policy.set_training_mode(mode)
        assert policy.training is mode
        assert all(m.training is mode for m in policy.q_net.modules())
    # the target network keeps whatever SB3 set for it (SB3 only switches q_net)
    assert all(m.training is False for m in policy.q_net_target.modules())
