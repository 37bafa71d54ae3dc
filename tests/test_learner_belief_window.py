"""The rollouts' belief window: the same belief features as the whole square's likelihood filter, step for step,
and the noise posterior computed where its weight lies equal to the one computed on the whole sigma grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flightsim.grid import range_bins
from flightsim.world import WorldConfig
from learner.estimates import world_learning
from learner.estimates.rollouts import Drones, move, observe, q_forward, rollout
from learner.task import belief, belief_window

CONFIG = WorldConfig()
BELIEF_MODEL = Path(__file__).resolve().parents[1] / "mission_files" / "models" / "episodic-belief"


@pytest.fixture(scope="module")
def belief_layers():
    from learner.dqn.model_io import load_agent
    from learner.estimates.rollouts import greedy_layers

    return greedy_layers(load_agent(BELIEF_MODEL).model)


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
    window = belief_window.BeliefWindow(whole.belief.copy(), np.arange(40), whole.belief_noise, CONFIG)
    draws = np.random.default_rng(7)
    live = np.arange(40)
    for _ in range(25):
        want = belief.features(whole.possible(CONFIG), whole.cell, CONFIG)
        assert np.array_equal(window.features(live, whole.cell), want)
        found = move(whole, rng.integers(0, 4, size=len(live)), CONFIG, "belief", 0.1, noise, draws)
        window.update(live, whole.cell[:, 0] * CONFIG.cells + whole.cell[:, 1], range_bins(whole.seen_range, CONFIG))
        keep = np.flatnonzero(~found)
        whole, live = whole.take(keep), live[keep]
        # each slot's sums are the filter's own numbers on its cells, and no cell it left out lies below its floor
        for row, slot in enumerate(live):
            cols, sums = window.entries(slot)
            assert np.array_equal(sums, whole.belief[row, cols])
            left_out = np.ones(whole.belief.shape[1], dtype=bool)
            left_out[cols] = False
            assert np.where(left_out, whole.belief[row], np.inf).min() >= window.floor[slot]
    if margin_nats < 1:
        assert window.rebuilt > 0  # the check failed and slots were rebuilt: that path was taken


def _whole_square_rollout(layers, d: Drones, first, left, sigma, noise, rng) -> tuple[np.ndarray, np.ndarray]:
    """`rollout`'s loop on the whole square's likelihood filter (`observe`, `move`): the reference."""
    n = len(d.cell)
    success, steps = np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
    rows, t = np.arange(n), 0
    while len(rows):
        t += 1
        acts = first[rows] if t == 1 else q_forward(layers, observe(d, "belief", CONFIG)).argmax(axis=1)
        found = move(d, acts, CONFIG, "belief", sigma, noise, rng)
        success[rows[found]], steps[rows[found]] = True, t
        keep = ~found & (left[rows] > t)
        rows, d = rows[keep], d.take(np.flatnonzero(keep))
    return success, steps


@pytest.mark.parametrize("margin_nats", [belief_window.MARGIN_NATS, 0.05])
@pytest.mark.parametrize("noise,sigma", [(0.0, 0.0), (0.3, 0.1), (1.0, 0.0)])
def test_the_compiled_rollout_equals_the_whole_square_rollout(monkeypatch, belief_layers, margin_nats, noise, sigma):
    monkeypatch.setattr(belief_window, "MARGIN_NATS", margin_nats)
    rng = np.random.default_rng(int(10 * noise) + 3)
    d = _batch(rng, 60, max(noise, 0.05))
    first = rng.integers(0, 4, size=60)
    left = rng.integers(1, 60, size=60)
    want = _whole_square_rollout(belief_layers, d.take(np.arange(60)), first, left, sigma, noise,
                                 np.random.default_rng(5))
    got = rollout(belief_layers, "belief", CONFIG, d, first, left, sigma, noise, np.random.default_rng(5))
    assert np.array_equal(got.success, want[0]) and np.array_equal(got.steps, want[1])
    assert want[0].sum() > 10 and len(np.unique(want[1][want[0]])) > 3  # rollouts that find, at many steps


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


def test_the_compiled_encoding_is_the_encoders_and_refuses_a_state_outside_its_ranges():
    """`_encode_slots` gives `encode_rows`' rows for the live slots; a state the codec has no entry for is an error,
    not a read past the table's end."""
    from learner.estimates.window_rollout import _encode_slots
    from learner.task.observation import codec_table, distance_bins, encode_rows

    rng = np.random.default_rng(5)
    n, bins = 30, distance_bins(CONFIG)
    cell = rng.integers(0, CONFIG.cells, (n, 2))
    seen_bin = rng.integers(0, bins + 1, n).astype(float)
    delta, prev = rng.integers(-10, 11, n), rng.integers(-1, 4, n)
    zeros = np.zeros(n, dtype=np.int64)
    live = np.sort(rng.choice(n, 12, replace=False))
    features = np.column_stack([rng.integers(0, 101, (12, 4)), rng.integers(1, 1601, 12), rng.integers(0, 79, 12)])
    codec = codec_table("belief", CONFIG.cells, bins)
    got = _encode_slots(live, cell, seen_bin, delta, prev, zeros, zeros - 1, 1, features, codec.table, codec.source,
                        codec.low)
    want = encode_rows(cell[live, 0], cell[live, 1], seen_bin[live], [(delta[live], prev[live])], CONFIG.cells - 1,
                       bins, features)
    assert got.tobytes() == want.tobytes()
    delta[live[3]] = -11  # one decimetre more than a move can change the range
    with pytest.raises(ValueError, match="outside the observation codec"):
        _encode_slots(live, cell, seen_bin, delta, prev, zeros, zeros - 1, 1, features, codec.table, codec.source,
                      codec.low)
