"""Every reward case of both tasks, the time limit, the refused move, the respawn."""

import pytest

from flightsim.world import WorldConfig
from learner.task.grid_env import make_grid_env
from learner.task.rewards import (EPISODIC, NON_EPISODIC, NON_EPISODIC_AWAY, REWARDS, check_reward, feasible_outcomes,
                             max_reward, outcome, step_reward)

LEFT, RIGHT, FORWARD, BACKWARD = range(4)


def env_at(task, start, mailbox, obs="paper", reward=None):
    """An environment whose drone and (first) mailbox sit at given cells."""
    cfg = WorldConfig(mailboxes=[(mailbox[0] + 0.5, mailbox[1] + 0.5), (30.5, 30.5)], respawn=task == "non-episodic")
    env = make_grid_env(task, obs, world=cfg, reward=reward)
    env.reset(seed=0)
    env.backend.cell = start
    env.backend.world.reset()
    env.builder.reset(*env.backend.position, env.backend.range)
    return env


def test_episodic_closer_pays_step_plus_one():
    env = env_at("episodic", (10, 10), (10, 20))
    _, r, term, trunc, _ = env.step(RIGHT)
    assert r == pytest.approx(-0.1 + 1.0)
    assert not term and not trunc


def test_episodic_farther_pays_step_minus_one():
    env = env_at("episodic", (10, 10), (10, 20))
    _, r, *_ = env.step(LEFT)
    assert r == pytest.approx(-0.1 - 1.0)


def test_episodic_unchanged_distance_pays_only_the_step():
    # A mailbox on the line between two east cells is equally far from both.
    env = env_at("episodic", (10, 10), (0, 0))
    env.backend.world.mailbox = (15.5, 11.0)
    before = env.backend.range
    _, r, *_ = env.step(RIGHT)
    assert env.backend.range == pytest.approx(before)
    assert r == pytest.approx(-0.1)


def test_refused_move_out_of_square_stays_and_pays_minus_100():
    env = env_at("episodic", (5, 0), (20, 20))
    _, r, term, trunc, info = env.step(LEFT)
    assert info["refused"]
    assert env.backend.cell == (5, 0)
    assert r == pytest.approx(-0.1 - 100.0)
    assert not term and not trunc


def test_episodic_find_terminates_with_100_9():
    env = env_at("episodic", (10, 10), (10, 11))
    _, r, term, trunc, info = env.step(RIGHT)
    assert info["found"] and term and not trunc
    assert r == pytest.approx(-0.1 + 1.0 + 100.0)


def test_time_limit_truncates_at_150_with_minus_100():
    env = env_at("episodic", (0, 0), (39, 39))
    total_steps = 0
    for i in range(150):
        _, r, term, trunc, _ = env.step(LEFT if i % 2 else RIGHT)
        total_steps += 1
        if i < 149:
            assert not trunc and not term
    assert trunc and not term and total_steps == 150
    # last move was LEFT (farther from a mailbox to the east): -0.1 - 1 - 100
    assert r == pytest.approx(-0.1 - 1.0 - 100.0)


def test_non_episodic_rewards_and_respawn():
    env = env_at("non-episodic", (10, 10), (10, 12))
    _, r, *_ = env.step(LEFT)
    assert r == pytest.approx(0.0)  # farther: nothing in the non-episodic task
    _, r, *_ = env.step(RIGHT)
    assert r == pytest.approx(1.0)
    _, r, term, trunc, info = env.step(RIGHT)
    _, r2, term2, trunc2, info2 = env.step(RIGHT)
    assert info2["found"] and r2 == pytest.approx(101.0)
    assert not term2 and not trunc2
    assert env.backend.world.mailbox == (30.5, 30.5)  # respawned: the next mailbox of the list
    assert env.finds == 1
    _, r, *_ = env_at("non-episodic", (0, 3), (5, 5)).step(BACKWARD)
    assert r == pytest.approx(-100.0)


def test_non_episodic_has_no_time_limit():
    env = make_grid_env("non-episodic")
    env.reset(seed=3)
    for _ in range(400):
        *_, term, trunc, _ = env.step(env.action_space.sample())
        assert not term and not trunc


def test_r_max_is_derived_from_the_reward_definition():
    assert max_reward("episodic") == EPISODIC.found == 100.0
    assert max_reward("non-episodic") == NON_EPISODIC.found + NON_EPISODIC.closer == 101.0


def test_outcome_find_counts_as_closer_even_after_respawn():
    o = outcome(refused=False, range_before=1.0, range_after=25.0, found=True)
    assert o.closer and not o.farther and o.found
    assert step_reward(NON_EPISODIC, o) == 101.0


def test_non_episodic_away_pays_minus_one_for_a_step_away_and_otherwise_the_paper():
    env = env_at("non-episodic", (10, 10), (10, 12), reward="non-episodic-away")
    assert env.reward == "non-episodic-away" and env.rewards is NON_EPISODIC_AWAY
    _, r, *_ = env.step(LEFT)
    assert r == pytest.approx(-1.0)  # farther: -1, the one term that differs from the paper's
    _, r, *_ = env.step(RIGHT)
    assert r == pytest.approx(1.0)
    env.step(RIGHT)
    _, r, term, trunc, info = env.step(RIGHT)
    assert info["found"] and r == pytest.approx(101.0) and not term and not trunc
    assert env.backend.world.mailbox == (30.5, 30.5)
    _, r, *_ = env_at("non-episodic", (0, 3), (5, 5), reward="non-episodic-away").step(BACKWARD)
    assert r == pytest.approx(-100.0)


def test_oscillation_pays_nothing_with_the_variant_and_plus_one_with_the_paper():
    # Why the variant exists: back and forth earns +1 per two steps under the paper's reward.
    for reward, expected in (("non-episodic", 1.0), ("non-episodic-away", 0.0)):
        env = env_at("non-episodic", (10, 10), (10, 30), reward=reward)
        total = sum(env.step(a)[1] for a in (LEFT, RIGHT) * 10)
        assert total == pytest.approx(10 * expected)


def test_the_paper_reward_is_every_default():
    assert make_grid_env("non-episodic").reward == "non-episodic"
    assert make_grid_env("episodic").reward == "episodic"
    assert check_reward("non-episodic") == "non-episodic"
    with pytest.raises(ValueError, match="unknown reward"):
        check_reward("non-episodic", "nope")
    with pytest.raises(ValueError, match="defined for the non-episodic task"):
        make_grid_env("episodic", reward="non-episodic-away")


def test_r_max_of_every_reward_is_its_largest_single_step_reward():
    assert max_reward("non-episodic-away") == NON_EPISODIC_AWAY.found + NON_EPISODIC_AWAY.closer == 101.0
    assert make_grid_env("non-episodic", reward="non-episodic-away").r_max == 101.0
    for name, spec in REWARDS.items():
        if spec.task == "non-episodic":
            assert max_reward(name) == max(step_reward(spec, o) for o in feasible_outcomes())
