"""Learning the world from the flight: range noise from the readings, move failures, seconds per move."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flightsim.grid import MOVES
from flightsim.world import WorldConfig
from learner.estimates.world_learning import (EXACT_BELOW_M, Learned, RunningMean, WorldArguments, WorldLearner,
                                              beta_quantile, chi2_quantile, combined_spread, interval_ends,
                                              known_mailbox_noise, move_failures, parameter_spread, range_noise,
                                              world_arguments)

CFG = WorldConfig()
MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def _flight(rng: np.random.Generator, sigma: float, k: int) -> tuple[np.ndarray, tuple[float, float]]:
    """k noisy readings along a random walk over the cell centres that never stands on the mailbox (no find yet)."""
    box = tuple((rng.integers(0, CFG.cells, size=2) + 0.5) * CFG.cell)
    while True:
        cell = rng.integers(0, CFG.cells, size=2)
        path = [cell.copy()]
        while len(path) < k:
            nxt = cell + MOVES[rng.integers(4)]
            if np.all((nxt >= 0) & (nxt < CFG.cells)):
                cell = nxt
                path.append(cell.copy())
        pos = (np.array(path) + 0.5) * CFG.cell
        true = np.hypot(pos[:, 0] - box[0], pos[:, 1] - box[1])
        if true.min() >= CFG.found_radius:
            break
    ranges = np.maximum(true + rng.normal(0.0, sigma, k), 0.0)  # the sensor never reads below zero
    return np.column_stack([pos, ranges]), box


@pytest.mark.parametrize("sigma", [0.3, 1.0])
def test_noise_is_recovered_from_the_readings_alone(sigma: float) -> None:
    """30 readings, mailbox unknown: the 80 % interval holds the true noise in about 80 % of flights, mean unbiased."""
    rng = np.random.default_rng(int(sigma * 10))
    held, values = 0, []
    for _ in range(50):
        h, box = _flight(rng, sigma, 30)
        post = range_noise([h], CFG)
        e = post.estimate
        held += e.low <= sigma <= e.high
        values.append(e.value)
        assert e.count == 30 and e.low < e.value < e.high
    assert 0.6 <= held / 50 <= 0.96
    assert np.mean(values) == pytest.approx(sigma, rel=0.06)


def test_noise_and_the_mailbox_are_found_together() -> None:
    """The readings that give the noise also pin the mailbox: the posterior's most likely cell is the true one."""
    h, box = _flight(np.random.default_rng(3), 0.3, 30)
    post = range_noise([h], CFG)
    assert post.mailbox == box
    assert post.estimate.low <= 0.3 <= post.estimate.high
    assert post.ml <= post.estimate.value * 1.1  # fitting the cell to the readings soaks up some of their error


def test_interval_narrows_with_more_readings() -> None:
    """Average width over 10 flights: 10 readings > 30 > 100, about as 1/sqrt(readings)."""
    widths = {}
    for k in (10, 30, 100):
        rng = np.random.default_rng(7)
        w = [range_noise([_flight(rng, 1.0, k)[0]], CFG).estimate for _ in range(10)]
        widths[k] = np.mean([e.high - e.low for e in w])
    assert widths[10] > widths[30] > widths[100]
    assert widths[100] < 0.7 * widths[30] and widths[30] < 0.75 * widths[10]


def test_after_a_find_the_residuals_count_directly() -> None:
    """Known mailbox: the chi-square interval of the residuals; the grid posterior under a flat log prior agrees."""
    rng = np.random.default_rng(11)
    h, box = _flight(rng, 0.5, 40)
    e = known_mailbox_noise(h, box)
    res = h[:, 2] - np.hypot(h[:, 0] - box[0], h[:, 1] - box[1])
    ss = float(np.sum(res ** 2))
    assert e.value == pytest.approx(math.sqrt(ss / 40))
    # chi-square with 40 degrees of freedom: 10th percentile 29.051, 90th 51.805
    assert e.low == pytest.approx(math.sqrt(ss / 51.805), rel=1e-4)
    assert e.high == pytest.approx(math.sqrt(ss / 29.051), rel=1e-4)
    grid = range_noise([h], CFG, [box], prior_log_sd=None).estimate
    assert grid.low == pytest.approx(e.low, rel=0.05) and grid.high == pytest.approx(e.high, rel=0.05)
    # One reading of an unknown mailbox fits every noise (the mailbox may lie anywhere on its ring): the prior's
    # interval, 0.3 m times e to the -+1.28; of a known mailbox it is a residual and narrows the interval.
    unknown = range_noise([h[:1]], CFG).estimate
    assert unknown.low == pytest.approx(0.3 * math.exp(-1.2816), rel=0.05)
    assert unknown.high == pytest.approx(0.3 * math.exp(1.2816), rel=0.05)
    known = range_noise([h[:1]], CFG, [box]).estimate
    assert known.high / known.low < unknown.high / unknown.low


def test_segments_share_the_noise() -> None:
    """Two segments (a found one and an open one) tell more than the open one alone."""
    rng = np.random.default_rng(5)
    (h1, b1), (h2, _) = _flight(rng, 1.0, 20), _flight(rng, 1.0, 20)
    both = range_noise([h1, h2], CFG, [b1, None]).estimate
    alone = range_noise([h2], CFG).estimate
    assert both.count == 40 and both.high - both.low < alone.high - alone.low
    with pytest.raises(ValueError, match="2 segments but 1 mailboxes"):
        range_noise([h1, h2], CFG, [b1])


def test_an_exact_sensor_is_simulated_as_exact() -> None:
    """Exact readings: the noise sits at the grid's floor and the estimate simulates none."""
    h, _ = _flight(np.random.default_rng(2), 0.0, 30)
    e = range_noise([h], CFG).estimate
    assert e.high < EXACT_BELOW_M
    args = world_arguments(e, None)
    assert args.range_noise == 0.0 and args.range_sigma == e.value and args.sigma == 0.0


def test_no_readings_give_no_estimate_and_the_defaults() -> None:
    """Nothing read: None, and the estimate runs with the pilot's constants (no failures, no noise, 0.3 m posterior)."""
    assert range_noise([], CFG) is None
    assert range_noise([np.empty((0, 3))], CFG) is None
    assert range_noise([np.array([[1.5, 1.5, np.nan]])], CFG) is None  # a lost reading is no reading
    h, _ = _flight(np.random.default_rng(4), 0.3, 10)
    assert range_noise([np.vstack([h, [[2.5, 2.5, np.inf]]])], CFG).estimate == range_noise([h], CFG).estimate
    assert known_mailbox_noise(np.empty((0, 3)), (1.5, 1.5)) is None
    learner = WorldLearner(CFG)
    assert learner.noise() is None
    assert learner.arguments() == WorldArguments(0.0, 0.0, 0.3)
    assert world_arguments(None, None) == (0.0, 0.0, 0.3)


def test_world_arguments_from_learned_values() -> None:
    """The noise is simulated and the posterior weighed at its value; failures at their share."""
    args = world_arguments(Learned(1.0, 0.8, 1.25, 30), move_failures(20, 2).estimate)
    assert args == WorldArguments(0.1, 1.0, 1.0)
    kind, harsh = interval_ends(Learned(1.0, 0.8, 1.25, 30), move_failures(20, 2).estimate)
    assert (kind.range_noise, harsh.range_noise) == (0.8, 1.25)
    assert kind.sigma < 0.1 < harsh.sigma and kind.range_sigma == harsh.range_sigma == 1.0


def test_move_failures_beta_posterior() -> None:
    """Jeffreys posterior Beta(failed + 1/2, ok + 1/2) with its 80 % equal-tailed interval."""
    f = move_failures(100, 3)
    assert (f.alpha, f.beta) == (3.5, 97.5)
    assert f.mean == pytest.approx(3.5 / 101)
    assert f.estimate.value == 0.03 and f.estimate.count == 100
    # scipy.stats.beta.ppf([0.1, 0.9], 3.5, 97.5)
    assert f.estimate.low == pytest.approx(0.0142433, abs=1e-6) and f.estimate.high == pytest.approx(0.0590381, abs=1e-6)
    assert f.estimate.stderr == pytest.approx(math.sqrt(3.5 * 97.5 / (101 ** 2 * 102)))
    none = move_failures(50, 0).estimate
    assert none.value == 0.0 and none.low == 0.0 and 0 < none.high < 0.05
    prior = move_failures(0, 0).estimate  # nothing flown yet: the prior's own interval
    assert prior.value == 0.0 and prior.low == pytest.approx(0.0244717, abs=1e-6)
    assert prior.high == pytest.approx(0.9755283, abs=1e-6)
    with pytest.raises(ValueError, match="failed moves"):
        move_failures(3, 4)


def test_quantile_functions() -> None:
    """The chi-square and Beta quantiles the intervals use, at known values."""
    assert chi2_quantile(0.1, 30) == pytest.approx(20.5992346, rel=1e-7)
    assert chi2_quantile(0.9, 1) == pytest.approx(2.7055435, rel=1e-7)
    assert beta_quantile(0.9, 50, 50) == pytest.approx(0.5639736, abs=1e-7)
    assert beta_quantile(0.5, 2, 2) == pytest.approx(0.5, abs=1e-9)


def test_seconds_per_move_running_mean() -> None:
    """Welford's mean and standard error equal the batch formulas; untimed moves are skipped."""
    m = RunningMean()
    assert m.learned() is None
    m.add(2.0)
    assert m.learned().value == 2.0 and math.isinf(m.learned().high)
    for v in (2.4, math.nan, 1.8, 2.2):
        m.add(v)
    x = np.array([2.0, 2.4, 1.8, 2.2])
    e = m.learned()
    assert e.count == 4 and e.value == pytest.approx(x.mean())
    assert e.stderr == pytest.approx(x.std(ddof=1) / 2)
    assert e.high - e.value == pytest.approx(1.2815516 * e.stderr)


def test_world_learner_keeps_segments_and_moves() -> None:
    """Readings until a find close a segment with its mailbox at the find's cell centre; moves give the failures."""
    rng = np.random.default_rng(9)
    h, box = _flight(rng, 0.5, 25)
    learner = WorldLearner(CFG)
    for row in h:
        learner.reading(*row)
    learner.found(box[0] + 0.2, box[1] - 0.3)  # the drone's position at the find, not quite the centre
    assert learner.mailboxes == [box, None] and learner.segments[-1] == []
    for i in range(20):
        learner.move(failed=i % 10 == 0, seconds=2.0 + 0.1 * (i % 3))
    args = learner.arguments()
    e = learner.noise().estimate
    assert e == range_noise([h], CFG, [box]).estimate
    assert args == WorldArguments(0.1, e.value, e.value)
    assert learner.seconds.count == 20


def test_parameter_uncertainty_moves_the_success_estimate() -> None:
    """Few moves flown, one failed: success varies across the failure interval; known exactly, it adds nothing."""
    from stable_baselines3 import DQN

    from learner.estimates.rollouts import Drones, greedy_layers
    from protocol.state import Discrete

    layers = greedy_layers(DQN.load(MODELS / "episodic-history" / "model.zip", device="cpu"))
    drones = Drones.at(Discrete(20, 20, 5), 5.0)
    hist = [np.array([[20.5, 20.5, 5.0]])]
    left = np.array([10])
    failures = move_failures(8, 1).estimate
    c = parameter_spread(layers, "history", CFG, drones, hist, left, None, failures)
    assert c.shape == (1, 4) and np.all(c > 0.0)
    again = parameter_spread(layers, "history", CFG, drones, hist, left, None, failures)
    np.testing.assert_array_equal(c, again)  # its own generator: the same numbers every time
    assert np.all(parameter_spread(layers, "history", CFG, drones, hist, left, None, None) == 0.0)
    np.testing.assert_allclose(combined_spread(np.array([0.03]), np.array([0.04])), [0.05])
