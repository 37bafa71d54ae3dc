"""The batched trainer in a noisy world: its grid step matches the envs', and the noise reaches every agent's env."""

from __future__ import annotations

import json

import numpy as np

from flightsim.grid import Noise
from learner.batched.dqn import AgentJob, BatchedDQN, train_agents_batched
from learner.batched.grid import GridBatch
from learner.task.grid_env import make_grid_env

NOISE = Noise((0.0, 1.5), (0.0, 0.2))


def test_grid_batch_steps_a_noisy_world_exactly_as_the_environments():
    """learner.batched.grid against MailboxSearchEnv.step with noise: observations, rewards, ends, finds."""
    def make():
        envs = [make_grid_env(t, "history2", reward=r, noise=NOISE) for t, r in
                (("episodic", None), ("non-episodic", "non-episodic-away"))]
        for i, e in enumerate(envs):
            e.reset(seed=70 + i)
        return envs

    ours, ref = make(), make()
    grid = GridBatch(ours)
    rng = np.random.default_rng(3)
    finds = ends = 0
    for _ in range(1500):
        acts = []
        for e in ref:
            (n, east), (mn, me) = e.backend.position, e.backend.world.mailbox
            toward = [a for a, ok in enumerate((me < east, me > east, mn > n, mn < n)) if ok] or [0]
            acts.append(int(rng.choice(toward)) if rng.random() < 0.6 else int(rng.integers(0, 4)))
        obs, rew, term, trunc, found = grid.step(np.array(acts))
        for k, e in enumerate(ref):
            o, r, te, tr, info = e.step(acts[k])
            assert np.array_equal(o, obs[k]) and r == rew[k] and (te, tr, info["found"]) == (term[k], trunc[k], found[k])
            if te or tr:
                ends += 1
                assert np.array_equal(e.reset()[0], grid.reset(k))
        finds += int(found.sum())
    assert finds > 10 and ends > 5


def test_the_jobs_noise_reaches_each_agents_env_and_train_json(tmp_path):
    """A job's Noise is its env's; an exact job's env stays exact; train.json records it."""
    noisy = AgentJob("episodic", "belief", 1, tmp_path / "n", 300, noise=NOISE)
    exact = AgentJob("episodic", "belief", 2, tmp_path / "e", 300)
    batch = BatchedDQN([noisy, exact])
    assert batch.agents[0].env.backend.noise == NOISE and batch.agents[1].env.backend.noise is None
    train_agents_batched([noisy, exact])
    meta = json.loads((tmp_path / "n" / "train.json").read_text())
    assert meta["noise"] == {"range_noise": [0.0, 1.5], "move_failure": [0.0, 0.2]}
    assert "noise" not in json.loads((tmp_path / "e" / "train.json").read_text())
