"""The noisy grid world: range-sensor noise and move failures, per episode from a range (domain randomization)."""

from __future__ import annotations

import numpy as np
import pytest

from flightsim.grid import GridWorld, Noise
from flightsim.world import WorldConfig
from learner.task.grid_env import make_grid_env


def run_episode(env, seed: int, actions: list[int]) -> list:
    """Everything an episode shows: observations, rewards, ends, infos."""
    out = [env.reset(seed=seed)]
    for a in actions:
        out.append(env.step(a))
    return out


def same(a, b) -> bool:
    """Deep equality of episode records (arrays by value)."""
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


@pytest.mark.parametrize("mode", ["history2", "belief"])
def test_a_seeded_noisy_episode_reproduces(mode):
    """Two envs, the same seed and actions: the same noisy readings, failures, rewards and beliefs; another seed differs."""
    noise = Noise((0.0, 1.5), (0.0, 0.2))
    actions = [int(a) for a in np.random.default_rng(5).integers(0, 4, 60)]
    first = run_episode(make_grid_env("non-episodic", mode, noise=noise), 11, actions)
    again = run_episode(make_grid_env("non-episodic", mode, noise=noise), 11, actions)
    other = run_episode(make_grid_env("non-episodic", mode, noise=noise), 12, actions)
    assert same(first, again)
    assert not same(first, other)


def test_noise_keeps_the_starts_and_mailboxes_of_a_seed():
    """The noise draws from a stream of its own: a seed's start cell and mailbox are the exact world's."""
    for seed in range(20):
        exact, noisy = GridWorld(seed=seed), GridWorld(seed=seed, noise=Noise((1.0, 1.0), (0.1, 0.1)))
        assert exact.cell == noisy.cell and tuple(exact.world.mailbox) == tuple(noisy.world.mailbox)


def test_a_zero_noise_world_reads_and_moves_as_the_exact_one():
    """Noise at level 0: the same observations and rewards as the exact world, step for step."""
    actions = [int(a) for a in np.random.default_rng(2).integers(0, 4, 300)]
    exact = run_episode(make_grid_env("non-episodic", "history2"), 3, actions)
    zero = run_episode(make_grid_env("non-episodic", "history2", noise=Noise()), 3, actions)
    assert same(exact, zero)


def test_the_range_noise_has_the_stated_spread():
    """Reading minus true range over many steps: mean about 0, standard deviation the level given (clipping aside)."""
    sigma = 0.8
    g = GridWorld(WorldConfig(), seed=1, noise=Noise((sigma, sigma)))
    errors = []
    rng = np.random.default_rng(0)
    for _ in range(20000):
        g.move(int(rng.integers(0, 4)))
        if g.true_range > 4 * sigma:  # far from the mailbox: the clip at 0 m never bites
            errors.append(g.range - g.true_range)
    errors = np.array(errors)
    assert len(errors) > 10000
    assert abs(errors.mean()) < 0.03 and abs(errors.std() - sigma) < 0.03
    assert g.range == g.range  # one reading per step, however often it is read


def test_moves_fail_at_the_stated_rate_and_are_not_refusals():
    """A failed move leaves the drone where it was, is not a refusal, and happens at the rate given."""
    g = GridWorld(WorldConfig(), seed=4, noise=Noise(move_failure=(0.25, 0.25)))
    rng = np.random.default_rng(1)
    tried = failed = 0
    for _ in range(8000):
        before = g.cell
        res = g.move(int(rng.integers(0, 4)))
        if res.refused:
            assert g.cell == before
            continue
        tried += 1
        if g.cell == before and not res.found:
            failed += 1
            assert res.range_after == res.range_before
    assert abs(failed / tried - 0.25) < 0.02


def test_domain_randomization_draws_each_episodes_levels_from_the_range():
    """Per episode, uniform over the ranges given: inside them, spread over them."""
    g = GridWorld(WorldConfig(), seed=0, noise=Noise((0.0, 1.5), (0.0, 0.1)))
    levels = []
    for seed in range(400):
        g.reset(seed)
        levels.append((g.range_noise, g.move_failure))
    noise, fail = np.array(levels).T
    assert noise.min() >= 0 and noise.max() <= 1.5 and fail.min() >= 0 and fail.max() <= 0.1
    assert abs(noise.mean() - 0.75) < 0.08 and abs(fail.mean() - 0.05) < 0.006
    assert noise.std() > 0.35  # spread over the range (uniform: 0.43), not one level


@pytest.mark.parametrize("bad", [((2.0, 1.0), (0, 0)), ((-1.0, 0.5), (0, 0)), ((0, 0), (0.0, 1.5))])
def test_bad_levels_are_refused(bad):
    with pytest.raises(ValueError, match="must be a range"):
        Noise(*bad)


def test_the_noisy_belief_keeps_the_mailbox_possible():
    """Under 1 m noise the belief weighs readings by their likelihood: the mailbox's cell stays among the possible
    cells on nearly every step, where the exact sensor's contradiction count rules it out on most."""
    from flightsim.grid import cell_index

    def kept(range_sigma):
        hits = total = 0
        for seed in range(6):
            env = make_grid_env("episodic", "belief", noise=Noise((1.0, 1.0)))
            env.reset(seed=seed)
            env.builder.range_sigma = range_sigma  # None: the exact sensor's count filter on the same readings
            env.builder.reset(*env.backend.position, env.backend.range)
            cfg = env.backend.config
            box = [int(cell_index(v, cfg)) for v in env.backend.world.mailbox]
            rng = np.random.default_rng(seed)
            for _ in range(40):
                _, _, term, trunc, _ = env.step(int(rng.integers(0, 4)))
                if term or trunc:
                    break
                viol = env.builder.belief.reshape(-1)
                hits += viol[box[0] * cfg.cells + box[1]] == viol.min()
                total += 1
        return hits / total

    assert kept(1.0) > 0.95
    assert kept(None) < 0.5
