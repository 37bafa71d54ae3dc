"""The rollouts' belief window: the same belief features as the whole square's likelihood filter, step for step,
and the noise posterior computed where its weight lies equal to the one computed on the whole sigma grid."""

from __future__ import annotations

import numpy as np
import pytest

from flightsim.grid import range_bins
from flightsim.world import WorldConfig
from learner.estimates import world_learning
from learner.estimates.rollouts import Drones, move, observe
from learner.task import belief, belief_window

CONFIG = WorldConfig()


def _batch(rng: np.random.Generator, n: int, noise: float) -> Drones:
    """Drones at random cells with random mailboxes, their likelihood belief started from a first noisy reading."""
    cells = rng.integers(0, CONFIG.cells, size=(n, 2))
    boxes = (rng.integers(0, CONFIG.cells, size=(n, 2)) + 0.5) * CONFIG.cell
    d = Drones.start(cells, boxes, CONFIG, noise, rng)
    d.belief_noise = np.full(n, noise)
    d.ensure_belief(CONFIG)
    return d


@pytest.mark.parametrize("margin_nats", [belief_window.MARGIN_NATS, 0.05])
@pytest.mark.parametrize("noise", [0.0, 0.3, 1.0])
def test_window_features_equal_the_whole_square_step_for_step(monkeypatch, margin_nats, noise):
    monkeypatch.setattr(belief_window, "MARGIN_NATS", margin_nats)
    rng = np.random.default_rng(int(10 * noise) + int(100 * margin_nats))
    whole = _batch(rng, 40, noise)
    windowed = whole.take(np.arange(40))
    window = belief_window.BeliefWindow(whole.belief.copy(), np.arange(40), whole.belief_noise, CONFIG)
    windowed.belief = None
    draws = np.random.default_rng(7), np.random.default_rng(7)
    rows = np.arange(40)
    for _ in range(25):
        want = observe(whole, "belief", CONFIG)
        got = observe(windowed, "belief", CONFIG, window=window)
        assert np.array_equal(want, got)
        acts = rng.integers(0, 4, size=len(rows))
        found = move(whole, acts, CONFIG, "belief", 0.1, noise, draws[0])
        found_w = move(windowed, acts, CONFIG, "belief", 0.1, noise, draws[1], window)
        assert np.array_equal(found, found_w)
        keep = np.flatnonzero(~found)
        whole, windowed, rows = whole.take(keep), windowed.take(keep, belief=False), rows[keep]
        window.take(keep)
        # each row's sums are the filter's own numbers on its cells, and no cell it left out lies below its floor
        assert np.array_equal(window.sq, whole.belief[window.row, window.col])
        left_out = np.ones(whole.belief.shape, dtype=bool)
        left_out[window.row, window.col] = False
        assert np.all(np.where(left_out, whole.belief, np.inf).min(axis=1) >= window.floor)
    if margin_nats < 1:
        assert window.rebuilt > 0  # the check failed and rows were rebuilt: that path was taken


def test_window_of_shared_rows_equals_copied_rows():
    rng = np.random.default_rng(3)
    d = _batch(rng, 3, 0.5)
    origin = np.array([0, 0, 1, 2, 2, 2])
    shared = belief_window.BeliefWindow(d.belief, origin, np.full(6, 0.5), CONFIG)
    copied = belief_window.BeliefWindow(d.belief[origin], np.arange(6), np.full(6, 0.5), CONFIG)
    cells = d.cell[origin]
    assert np.array_equal(shared.features(cells), copied.features(cells))
    assert np.array_equal(shared.features(cells), belief.features(
        belief.gaussian_possible(d.belief[origin], 0.5), cells, CONFIG))


@pytest.mark.parametrize("noise", [0.01, 0.3, 1.0, 3.0])
def test_noise_posterior_where_its_weight_lies_equals_the_whole_grid(monkeypatch, noise):
    rng = np.random.default_rng(int(100 * noise))
    segments, boxes = [], []
    for j in range(3):
        k = int(rng.integers(1, 60))
        box = rng.uniform(0, 40, 2)
        pos = rng.uniform(0, 40, (k, 2))
        segments.append(np.c_[pos, np.hypot(*(pos - box).T) + rng.normal(0, noise, k)])
        boxes.append(tuple(box) if j == 0 else None)
    got = world_learning.range_noise(segments, CONFIG, boxes)
    monkeypatch.setattr(world_learning, "REGION_NATS", np.inf)
    want = world_learning.range_noise(segments, CONFIG, boxes)
    for a, b in zip((got.estimate.value, got.estimate.low, got.estimate.high, got.estimate.stderr, got.ml),
                    (want.estimate.value, want.estimate.low, want.estimate.high, want.estimate.stderr, want.ml)):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-15)
    assert got.mailbox == want.mailbox
    assert np.count_nonzero(got.weights) < len(got.weights) or noise >= 3.0  # the region left sigmas out


def test_a_flights_learner_keeps_the_ended_segments_evidence_and_gives_the_same_posterior():
    rng = np.random.default_rng(5)
    learner = world_learning.WorldLearner(CONFIG)
    for j in range(3):
        box = (rng.integers(0, CONFIG.cells, 2) + 0.5) * CONFIG.cell
        for _ in range(int(rng.integers(3, 30))):
            pos = rng.uniform(0, 40, 2)
            learner.reading(*pos, float(np.hypot(*(pos - box)) + rng.normal(0, 0.3)))
        if j < 2:
            learner.found(*box)
    first = learner.noise()
    assert sorted(learner.closed_evidence) == [0, 1]  # the two ended segments, kept
    learner.reading(20.0, 20.0, 10.0)  # the open one grows: only it is computed again
    again = learner.noise()
    plain = world_learning.range_noise([np.array(s) for s in learner.segments], CONFIG, learner.mailboxes)
    assert again.estimate == plain.estimate and np.array_equal(again.weights, plain.weights)
    assert first.estimate != again.estimate
