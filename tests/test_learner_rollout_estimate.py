"""The rollout estimate's own numbers: success, expected steps and their interval against the grid environment.

The truth here is the Gymnasium task itself (`learner.task.search_env` on `flightsim.grid`) stepped
with the model's own `predict`, not the batched rollouts the estimate runs, so a wrong count of
steps, a wrong first move or a wrong weighting of the candidates fails these tests.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import DQN

from flightsim.grid import GridWorld, MoveResult
from flightsim.world import WorldConfig
from introspection.metrics import interval_share
from learner.estimates.rollout_estimate import RolloutSettings, estimate, unit_quantiles
from learner.estimates.rollouts import Drones, cell_centres, greedy_layers, mailbox_posterior
from learner.task.search_env import MailboxSearchEnv

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"
MODE = "history"
LIMIT = 150


@pytest.fixture(scope="module")
def model() -> DQN:
    """The shipped episodic agent with a memory of the last move."""
    return DQN.load(MODELS / f"episodic-{MODE}" / "model.zip", device="cpu")


class _FixedStart(GridWorld):
    """The grid world with the drone's start cell given (the mailbox comes from the config), and optionally the
    first reading: what the drone read at the start when that was not the true range (a noisy sensor)."""

    def __init__(self, config: WorldConfig, start: tuple[int, int], first: float | None = None) -> None:
        self.start, self.first = start, first
        super().__init__(config, seed=0)

    def reset(self, seed: int | None = None, start: tuple[int, int] | None = None) -> None:
        super().reset(seed, self.start)

    @property
    def range(self) -> float:
        return self.first if self.first is not None else super().range

    def move(self, action: int) -> MoveResult:
        first, self.first = self.first, None
        res = super().move(action)
        # The change the agent then sees is from what it read, to the true range after the move.
        return res if first is None else MoveResult(res.refused, first, res.range_after, res.found)


def _env(start: tuple[int, int], box: tuple[float, float], limit: int,
         first: float | None = None) -> tuple[MailboxSearchEnv, np.ndarray]:
    # The non-episodic task takes any step limit; the search below ends at the first find either way.
    cfg = WorldConfig(mailboxes=[box], respawn=True)
    env = MailboxSearchEnv(_FixedStart(cfg, start, first), "non-episodic", MODE, max_episode_steps=limit)
    obs, _ = env.reset(seed=0)
    return env, obs


def _decision_state(start, box, prefix, limit=LIMIT):
    """Fly the prefix moves; the decision state as the pilot hands it to the estimate (drone, readings, steps left)."""
    env, obs = _env(start, box, limit)
    readings = [(*env.backend.position, env.backend.range)]
    for a in prefix:
        obs, _, _, _, info = env.step(a)
        assert not info["found"]
        readings.append((*env.backend.position, env.backend.range))
    drones = Drones.at(env.builder.discrete, env.backend.range)
    return drones, np.array(readings), limit - env.steps


def _truth(model, start, box, prefix, action, limit=LIMIT, first=None) -> int | None:
    """Steps to the find after the prefix, taking `action` first and then the agent's greedy choice; None: no find."""
    env, obs = _env(start, box, limit, first)
    for a in prefix:
        obs, *_ = env.step(a)
    a, t = action, 0
    while True:
        obs, _, _, truncated, info = env.step(a)
        t += 1
        if info["found"]:
            return t
        if truncated:
            return None
        a = int(model.predict(obs, deterministic=True)[0])


def _estimate(model, drones, readings, steps_left, seed=0, **kw):
    settings = kw.pop("settings", RolloutSettings())
    return estimate(greedy_layers(model), MODE, WorldConfig(), drones, [readings], np.array([steps_left]),
                    np.random.default_rng(seed), settings=settings, **kw)


# (start cell, mailbox, prefix moves, step limit): three readings from cells not on one line pin the mailbox down.
PINNED = [((5, 5), (20.5, 30.5), (1, 2), LIMIT),
          ((30, 12), (9.5, 3.5), (0, 3), LIMIT),
          ((20, 20), (23.5, 14.5), (2, 1), LIMIT),
          ((10, 30), (2.5, 37.5), (3, 0), 22)]  # 20 steps left: only some first moves find it in time


@pytest.mark.parametrize("start, box, prefix, limit", PINNED)
def test_exact_posterior_equals_the_environment(model, start, box, prefix, limit) -> None:
    """One plausible mailbox, exact sensor, no failures: success and steps per action are the env's, spread 0."""
    drones, readings, left = _decision_state(start, box, prefix, limit)
    e = _estimate(model, drones, readings, left)
    assert e.candidates.tolist() == [1]
    truth = [_truth(model, start, box, prefix, a, limit) for a in range(4)]
    assert e.success[0].tolist() == [0.0 if t is None else 1.0 for t in truth]
    want = [np.nan if t is None else float(t) for t in truth]
    np.testing.assert_array_equal(e.steps[0], want)
    # One deterministic rollout per action: its interval is the middle 80 % of that count's unit bin.
    np.testing.assert_allclose(e.steps_low[0], np.array(want) - 0.4)
    np.testing.assert_allclose(e.steps_high[0], np.array(want) + 0.4)
    assert np.all(e.spread[0] == 0.0)


def test_the_cases_differ_across_actions(model) -> None:
    """The cases above test something: the first move changes the steps, and the tight limit fails some moves."""
    steps = {c: [_truth(model, *c[:3], a, c[3]) for a in range(4)] for c in PINNED}
    assert all(len(set(s)) > 1 for s in steps.values())
    assert None in steps[PINNED[-1]] and any(t is not None for t in steps[PINNED[-1]])


START, RING = (20, 20), 5.0
"""One exact reading 5 m from the start cell's centre: 12 cell centres on the ring (3-4-5 and 5-0 offsets)."""


def _ring_cells() -> list[tuple[float, float]]:
    c = np.array([START[0] + 0.5, START[1] + 0.5])
    offsets = {(dx, dy) for dx, dy in [(3, 4), (4, 3), (5, 0), (0, 5)] for dx in (dx, -dx) for dy in (dy, -dy)}
    return [tuple(map(float, c + o)) for o in sorted(offsets)]


def _ring_state(limit: int):
    box = _ring_cells()[0]
    drones, readings, left = _decision_state(START, box, (), limit)
    assert readings[0, 2] == RING
    return drones, readings, left


@pytest.mark.parametrize("limit", [LIMIT, 12])
def test_ring_posterior_weighs_every_candidate(model, limit) -> None:
    """One reading: success, steps and their interval are the equal-weight mix of the 12 ring mailboxes' truths."""
    drones, readings, left = _ring_state(limit)
    e = _estimate(model, drones, readings, left)
    ring = _ring_cells()
    assert len(ring) == 12 and e.candidates.tolist() == [12]
    for a in range(4):
        t = [_truth(model, START, box, (), a, limit) for box in ring]
        found = np.array([s for s in t if s is not None], dtype=float)
        assert e.success[0, a] == pytest.approx(len(found) / len(ring))
        if len(found) == 0:
            assert np.isnan(e.steps[0, a]) and np.isnan(e.steps_low[0, a]) and np.isnan(e.steps_high[0, a])
            continue
        assert e.steps[0, a] == pytest.approx(found.mean())
        # equal weights: the 10th and 90th percentiles of the found counts, each spread over its unit bin
        counts, n = np.unique(found, return_counts=True)
        cum = np.cumsum(n) / len(found)
        for q, got in ((0.1, e.steps_low[0, a]), (0.9, e.steps_high[0, a])):
            k = int(np.searchsorted(cum, q - 1e-12))
            assert got == pytest.approx(counts[k] - 0.5 + (q - (cum[k] - n[k] / len(found))) / (n[k] / len(found)))
    # Every plausible mailbox simulated once, deterministic outcomes: no sampling error even on a ring.
    assert np.all(e.spread == 0.0)


def test_an_uncertain_reading_weighs_candidates_by_their_posterior(model) -> None:
    """A reading trusted to 0.3 m: the estimate is the posterior-weighted mix of every plausible mailbox's truth."""
    drones, readings, left = _ring_state(12)
    cfg = WorldConfig()
    post = mailbox_posterior(readings, cfg, 0.3)
    plausible = np.flatnonzero(post > 1e-9 * post.max())
    e = _estimate(model, drones, readings, left, range_sigma=0.3, settings=RolloutSettings(max_candidates=10_000))
    assert e.candidates.tolist() == [len(plausible)] and len(plausible) > 50
    w = post[plausible] / post[plausible].sum()
    assert w.max() > 3 * w.min()  # the weights differ, so an unweighted mean would not pass
    boxes = [tuple(map(float, c)) for c in cell_centres(cfg)[plausible]]
    for a in range(4):
        # Each mailbox as the drone would meet it having read 5 m at the start, whatever its true range.
        t = np.array([_truth(model, START, box, (), a, 12, first=RING) or 0 for box in boxes], dtype=float)
        found = t > 0
        assert e.success[0, a] == pytest.approx(w[found].sum())
        assert e.steps[0, a] == pytest.approx(np.sum(w[found] * t[found]) / w[found].sum())
        assert e.steps_low[0, a] == unit_quantiles(t[found], w[found], (0.1,))[0]


def test_ring_interval_holds_the_spread_of_outcomes(model) -> None:
    """Mailboxes all round the drone take different steps: low < high, and 80 % of the true steps lie within."""
    drones, readings, left = _ring_state(LIMIT)
    e = _estimate(model, drones, readings, left)
    for a in range(4):
        t = np.array([_truth(model, START, box, (), a) for box in _ring_cells()], dtype=float)
        assert e.steps_low[0, a] < e.steps[0, a] < e.steps_high[0, a]
        # every ring mailbox equally likely: the interval holds 80 % of their steps, each count over its unit bin
        assert np.mean(interval_share(e.steps_low[0, a], e.steps_high[0, a], t)) == pytest.approx(0.8, abs=0.02)


def test_spread_is_positive_where_the_estimate_samples(model) -> None:
    """A drawn subset of the ring, or random move failures, leave a sampling error where success is uncertain."""
    drones, readings, left = _ring_state(9)  # 9 steps: about half the ring's mailboxes are found in time
    drawn = _estimate(model, drones, readings, left, settings=RolloutSettings(max_candidates=6))
    mixed = (drawn.success > 0) & (drawn.success < 1)
    assert mixed.any() and np.all(drawn.spread[mixed] > 0)
    failing = _estimate(model, drones, readings, left, sigma=0.2)
    mixed = (failing.success > 0) & (failing.success < 1)
    assert mixed.any() and np.all(failing.spread[mixed] > 0)


def test_interval_from_random_moves_brackets_the_mean(model) -> None:
    """Pinned mailbox but failing moves: the steps vary across repeats, low <= mean <= high and low < high somewhere."""
    drones, readings, left = _decision_state(*PINNED[0][:3])
    e = _estimate(model, drones, readings, left, sigma=0.3, settings=RolloutSettings(random_repeats=16))
    assert np.all(e.steps_low <= e.steps) and np.all(e.steps <= e.steps_high)
    assert np.any(e.steps_low < e.steps_high)


def test_seeded_estimates_repeat_and_leave_the_stream_alike(model) -> None:
    """The same seed gives the same numbers (interval included) and leaves the generator at the same draw."""
    drones, readings, left = _ring_state(LIMIT)
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(11)
        e = estimate(greedy_layers(model), MODE, WorldConfig(), drones, [readings], np.array([left]), rng, 0.1, 0.5,
                     settings=RolloutSettings(max_candidates=6))
        runs.append((e.success, e.steps, e.steps_low, e.steps_high, rng.random()))
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_unit_quantiles_spread_each_count_over_its_bin() -> None:
    """Whole step counts spread over [k - 0.5, k + 0.5]: one count gives 80 % of its bin, not a zero-width interval
    holding everything; equal weights on 10, 20, 30 put the 10th percentile 30 % into the first bin."""
    assert unit_quantiles(np.array([12.0]), np.array([1.0]), (0.1, 0.9)).tolist() == pytest.approx([11.6, 12.4])
    v = np.array([30.0, 10.0, 20.0])
    assert unit_quantiles(v, np.ones(3), (0.1, 0.5, 0.9)).tolist() == pytest.approx([9.8, 20.0, 30.2])
    assert unit_quantiles(v, np.array([0.05, 0.9, 0.05]), (0.1, 0.9)).tolist() == pytest.approx([9.5 + 0.1 / 0.9, 10.5])
    # repeated counts are one bin; the weights, not the number of rows, decide
    assert unit_quantiles(np.array([5.0, 5.0, 7.0]), np.array([0.25, 0.25, 0.5]), (0.5,)).tolist() == pytest.approx([5.5])
    # the interval's share of a flown count: whole inside, partly at the ends, none outside
    lo, hi = unit_quantiles(np.arange(10.0), np.ones(10), (0.1, 0.9))
    shares = interval_share(lo, hi, np.arange(10.0))
    assert shares.sum() == pytest.approx(8.0) and shares[0] == 0.0 and shares[5] == 1.0


@pytest.mark.parametrize("limit", [LIMIT, 12])
def test_steps_order_is_the_share_of_mailboxes_where_a_move_finds_sooner(model, limit) -> None:
    """On the ring: P(a sooner than b) = the share of the 12 mailboxes where a's find comes first (ties half)."""
    drones, readings, left = _ring_state(limit)
    e = _estimate(model, drones, readings, left)
    ring = _ring_cells()
    steps = [[_truth(model, START, box, (), a, limit) for a in range(4)] for box in ring]
    inf = float("inf")
    for a in range(4):
        for b in range(4):
            wins = [(sa if sa is not None else inf) < (sb if sb is not None else inf)
                    for sa, sb in ((row[a], row[b]) for row in steps)]
            ties = [(row[a] if row[a] is not None else inf) == (row[b] if row[b] is not None else inf) for row in steps]
            assert e.steps_order[0, a, b] == pytest.approx((sum(wins) + 0.5 * sum(ties)) / len(ring))
    assert np.allclose(e.steps_order[0] + e.steps_order[0].T, 1.0)
