"""The grid step's rules (flightsim.grid) and the observation codec (learner.task.observation): one drone and a batch
of drones give the same bits, and each rule does what the task says."""

import math

import numpy as np
import pytest

from flightsim.grid import (EPISODE_LIMIT, MAILBOX_SEED_OFFSET, GridWorld, at_limit, cell_index, centre_range,
                            change_steps, inside, is_found, mailbox_seed, move_batch, range_bins, searched_change)
from flightsim.world import MailboxWorld, WorldConfig
from learner.task.grid_env import make_grid_env
from learner.task.observation import Discrete, encode, encode_rows, state_key, state_keys
from learner.task.rewards import REWARDS, feasible_outcomes, outcome, stacked, step_reward
from protocol.state import BELIEF_FIELDS, OBS_MODES

CFG = WorldConfig()


def test_a_batch_of_moves_equals_grid_worlds_moved_one_by_one():
    """move_batch over N drones against N GridWorlds (the env's backend): cells, refusals, ranges and finds."""
    rng = np.random.default_rng(0)
    worlds = [GridWorld(WorldConfig(respawn=True), seed=s) for s in range(16)]
    for w, start in zip(worlds, [(0, 0), (39, 39), (0, 39), (39, 0)]):
        w.reset(seed=7, start=start)  # corners: the border refuses two of the four moves
    refusals = finds = 0
    for _ in range(300):
        cell = np.array([w.cell for w in worlds])
        boxes = np.array([w.world.mailbox for w in worlds])
        actions = rng.integers(0, 4, size=len(worlds))
        new, m = move_batch(cell, boxes, actions, CFG)
        for k, w in enumerate(worlds):
            res = w.move(int(actions[k]))
            assert (res.refused, res.found) == (m.refused[k], m.found[k])
            assert (res.range_before, res.range_after) == (m.before[k], m.after[k])  # the same bits
            assert w.cell == tuple(new[k])
        refusals += int(m.refused.sum())
        finds += int(m.found.sum())
    assert refusals > 10 and finds > 0


def test_failed_moves_stay_but_are_not_refusals():
    cell = np.array([[5, 5], [0, 0]])
    new, m = move_batch(cell, np.array([[20.5, 20.5]] * 2), np.array([1, 0]), CFG, failed=np.array([True, False]))
    assert new.tolist() == [[5, 5], [0, 0]]
    assert m.refused.tolist() == [False, True] and m.moved.tolist() == [False, False]
    assert m.after.tolist() == m.before.tolist()


def test_the_border_rule():
    assert inside(0, 0, 40) and inside(39, 39, 40)
    assert not inside(-1, 3, 40) and not inside(3, 40, 40) and not inside(40, 0, 40)
    assert inside(np.array([0, -1, 39, 40]), np.array([0, 0, 39, 5]), 40).tolist() == [True, False, True, False]


def test_the_range_is_math_hypot_on_every_cell_offset_of_the_grid():
    """sqrt(dn^2 + de^2) is what the world's math.hypot gives on the grid (numpy's hypot is not, at (27, 17))."""
    i, j = np.meshgrid(np.arange(40), np.arange(40), indexing="ij")
    for box in [(0.5, 0.5), (20.5, 13.5), (39.5, 39.5)]:
        world = MailboxWorld(CFG)
        world.mailbox = box
        want = np.array([[world.range_to((a + 0.5), (b + 0.5)) for b in range(40)] for a in range(40)])
        assert np.array_equal(centre_range(i, j, box[0], box[1], CFG.cell), want)
        assert centre_range(27, 17, 0.5, 0.5, 1.0) == math.hypot(27, 17)  # one drone: the same bits
    assert np.hypot(27.0, 17.0) != math.hypot(27.0, 17.0)  # why the core does not use numpy's hypot


def test_a_find_reports_the_change_to_the_mailbox_that_was_searched_for():
    # The range after the find may already be to the next mailbox (25 m): the change is to the found one.
    assert float(searched_change(1.0, 25.0, True)) == -1.0
    assert float(searched_change(3.0, 2.5, False)) == -0.5
    got = searched_change(np.array([1.0, 3.0]), np.array([25.0, 2.5]), np.array([True, False]))
    assert got.tolist() == [-1.0, -0.5]
    assert is_found(0.49, CFG) and not is_found(0.5, CFG)


def test_rounding_of_ranges_and_changes_half_to_even_and_clipped():
    assert [int(range_bins(r, CFG)) for r in (12.5, 13.5, 12.51, -3.0, 1e9)] == [12, 14, 13, 0, 57]
    assert [int(change_steps(c)) for c in (0.25, 0.75, -0.25, 3.0, -2.0)] == [2, 8, -2, 10, -10]
    values = np.array([12.5, 13.5, 12.51, -3.0, 1e9])
    assert range_bins(values, CFG).tolist() == [12, 14, 13, 0, 57]
    assert [int(cell_index(m, CFG)) for m in (-0.05, 0.0, 12.99, 40.02)] == [0, 0, 12, 39]


def test_the_step_limit_ends_an_episodic_episode_and_nothing_else():
    assert not at_limit(EPISODE_LIMIT - 1, EPISODE_LIMIT) and at_limit(EPISODE_LIMIT, EPISODE_LIMIT)
    assert not at_limit(10**6, None)
    env = make_grid_env("episodic")
    env.reset(seed=3)
    env.backend.world.mailbox = (1e6, 1e6)  # never found: the episode runs into the limit
    steps = 0
    while True:
        steps += 1
        _, _, terminated, truncated, _ = env.step(steps % 2)
        if terminated or truncated:
            break
    assert (steps, truncated) == (EPISODE_LIMIT, True)


def test_a_seeded_reset_seeds_the_mailbox_stream_with_the_offset():
    assert mailbox_seed(5) == 5 + MAILBOX_SEED_OFFSET
    for seed in range(5):
        world = GridWorld(CFG)
        world.reset(seed=seed)
        direct = MailboxWorld(CFG, mailbox_seed(seed))
        direct.spawn_away_from(*world.position)
        assert world.world.mailbox == direct.mailbox


def test_stacked_rewards_equal_each_agents_reward():
    specs = [REWARDS[name] for name in REWARDS]
    columns = stacked(specs)
    for o in feasible_outcomes():
        want = [step_reward(s, o) for s in specs]
        assert step_reward(columns, o).tolist() == want
    # outcome over columns: the same classification as one step at a time.
    before, after = np.array([3.0, 3.0, 3.0, 2.0]), np.array([2.0, 4.0, 3.0, 25.0])
    refused, found, limit = np.array([False, False, True, False]), np.array([False, False, False, True]), np.array([True] * 4)
    batch = step_reward(stacked([REWARDS["episodic"]] * 4), outcome(refused, before, after, found, limit))
    one = [step_reward(REWARDS["episodic"], outcome(bool(r), float(b), float(a), bool(f), True))
           for r, b, a, f in zip(refused, before, after, found)]
    assert batch.tolist() == one == [-0.1 + 1 - 100, -0.1 - 1 - 100, -0.1 - 100 - 100, -0.1 + 1 + 100]


def _states(mode: str, rng: np.random.Generator, n: int = 200) -> list[Discrete]:
    out = []
    for _ in range(n):
        x, y, d = (int(v) for v in rng.integers(0, [40, 40, 58]))
        belief = ()
        if mode == "belief":
            belief = (*(int(v) for v in rng.integers(0, 101, 4)), int(rng.integers(1, 1601)), int(rng.integers(0, 79)))
        out.append(Discrete(x, y, d, int(rng.integers(-10, 11)), int(rng.integers(-1, 4)), int(rng.integers(-10, 11)),
                            int(rng.integers(-1, 4)), belief).seen_in(mode))
    return out


@pytest.mark.parametrize("mode", OBS_MODES)
def test_one_encoder_for_one_state_and_a_batch_and_its_decoder_inverts_it(mode):
    states = _states(mode, np.random.default_rng(1))
    one = np.stack([encode(mode, s, CFG) for s in states])
    cols = np.array([[s.x, s.y, s.d] for s in states]).T
    memory = [(np.array([m[h][0] for m in (s.memory(mode) for s in states)]),
               np.array([m[h][1] for m in (s.memory(mode) for s in states)])) for h in range(len(states[0].memory(mode)))]
    belief = np.array([s.belief for s in states]) if mode == "belief" else None
    batch = encode_rows(*cols, memory, 39, 57, belief)
    assert batch.dtype == np.float32 and batch.tobytes() == one.tobytes()
    assert batch.shape[1] == 3 + 5 * len(memory) + (len(BELIEF_FIELDS) if mode == "belief" else 0)
    keys = [s.key(mode) for s in states]
    assert [tuple(k) for k in state_keys(batch, mode, 40, 57)] == keys
    assert [state_key(o, mode, 40, 57) for o in batch] == keys


@pytest.mark.parametrize("mode", OBS_MODES)
def test_the_codec_table_encodes_every_key_as_the_encoder_does(mode):
    """`codec_table` looks each encoded column up by the one key column it depends on: the same float32 bits as
    `encode_rows` for keys anywhere in their ranges, the ends included, on two squares."""
    from learner.task.observation import _encode_keys, codec_table, key_ranges

    rng = np.random.default_rng(2)
    for cells, bins in ((40, 57), (10, 15)):
        codec = codec_table(mode, cells, bins)
        ranges = key_ranges(mode, cells, bins)
        keys = np.stack([rng.integers(lo, hi + 1, 3000) for lo, hi in ranges], axis=1)
        keys[:2] = [[lo for lo, _ in ranges], [hi for _, hi in ranges]]
        want = _encode_keys(list(keys.T), mode, cells, bins)
        got = codec.table[np.arange(len(codec.table))[None, :], keys[:, codec.source] - codec.low[codec.source]]
        assert got.dtype == np.float32 and got.tobytes() == want.tobytes()
        assert codec.table.shape[0] == want.shape[1]
