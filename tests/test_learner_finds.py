"""`finds_per_1000` counts exactly what the Gymnasium non-episodic environment counts."""

from pathlib import Path

import pytest
from stable_baselines3 import DQN

from learner.experiments.finds import finds_per_1000, summarise
from learner.task.grid_env import make_grid_env

# The shipped episodic agent keeps finding in the non-episodic world too (about 30 per 1000
# steps), so the comparison exercises many respawns, not only the first mailbox.
MODEL = Path(__file__).resolve().parents[1] / "mission_files/models/episodic-history/model.zip"


def env_finds(model, seed: int, steps: int) -> int:
    """Finds of the greedy agent in the Gymnasium environment, one step at a time."""
    env = make_grid_env("non-episodic", "history")
    obs, _ = env.reset(seed=seed)
    info = {"finds": 0}
    for _ in range(steps):
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(int(action))
        assert not (terminated or truncated)
    return info["finds"]


@pytest.fixture(scope="module")
def model():
    return DQN.load(MODEL, device="cpu")


def test_batched_finds_equal_the_environment_seed_by_seed(model):
    seeds = [0, 1, 2, 7]
    batched = finds_per_1000(model, "history", seeds=seeds, steps=400)
    assert batched == [env_finds(model, s, 400) for s in seeds]
    assert min(batched) > 5  # the respawn path was exercised


def test_one_seed_alone_equals_it_in_a_batch(model):
    alone = finds_per_1000(model, "history", seeds=[3], steps=300)
    assert alone == finds_per_1000(model, "history", seeds=[5, 3, 9], steps=300)[1:2]


def test_summary():
    s = summarise([10, 20, 30])
    assert (s["mean"], s["min"], s["max"], s["finds"]) == (20.0, 10, 30, [10, 20, 30])
