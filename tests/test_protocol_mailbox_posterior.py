"""protocol.mailbox_posterior: the posterior the estimate weighs, and the station's words for it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightsim.world import WorldConfig
from learner.estimates.rollouts import mailbox_posterior
from protocol.mailbox_posterior import belief_of, cell_centres, compass, describe, posterior


def _reading(n: float, e: float, box: tuple[float, float]) -> tuple[float, float, float]:
    return (n, e, round(math.hypot(n - box[0], e - box[1]), 1))


def test_the_same_posterior_as_the_rollout_estimate() -> None:
    """Bit for bit the weights the rollout estimate samples its candidates from."""
    config = WorldConfig()
    box = (31.5, 27.5)
    history = np.array([_reading(n, e, box) for n, e in [(12.5, 8.5), (13.5, 8.5), (13.5, 9.5), (14.5, 9.5)]])
    ours = posterior(history, cell_centres(config.size, config.cell), config.found_radius, 0.3)
    assert np.array_equal(ours, mailbox_posterior(history, config, 0.3))


def test_readings_from_three_places_give_a_spot_at_the_mailbox() -> None:
    """Three non-collinear readings pin the mailbox: "within R m of N.. E.." with the mass it holds."""
    box = (31.5, 27.5)
    belief, w, centres = belief_of([_reading(n, e, box) for n, e in [(12.5, 8.5), (20.5, 8.5), (12.5, 16.5)]])
    assert belief.kind == "spot" and belief.mass >= 0.8
    assert math.hypot(belief.north - box[0], belief.east - box[1]) < 1.0
    assert belief.words() == (f"within {max(1, round(belief.radius_m))} m of N{round(belief.north)} E{round(belief.east)} "
                              f"({round(belief.mass * 100)} %)")
    assert w.sum() == pytest.approx(1.0) and belief.region[0] in {tuple(c) for c in centres}


def test_one_reading_in_the_middle_is_a_ring() -> None:
    """One range from the centre of the square: anywhere on a ring that far away."""
    belief, _, _ = belief_of([(20.5, 20.5, 12.0)])
    assert belief.kind == "ring" and belief.words() == "anywhere on a ring 12 m away"
    assert belief.cells > 20


def test_one_reading_from_a_corner_is_an_arc_to_one_side() -> None:
    """From the south-west corner the ring's only part inside the square lies to the north-east."""
    belief, _, _ = belief_of([(2.5, 2.5, 20.0)])
    assert belief.kind == "arc" and belief.words() == "on an arc 20 m away to the NE"


def test_spread_when_readings_say_little() -> None:
    """A wide noise model leaves the mailbox anywhere in many cells."""
    belief, _, _ = belief_of([(20.5, 20.5, 12.0)], range_sigma=6.0)
    assert belief.kind == "spread" and belief.words().startswith("anywhere in ")
    assert belief.cells > 200


def test_compass_points() -> None:
    """Eight points, north up, east right."""
    assert [compass(1, 0), compass(1, 1), compass(0, 1), compass(-1, -1), compass(0, -1)] == ["N", "NE", "E", "SW", "W"]


def test_describe_holds_the_asked_mass() -> None:
    """The region is the smallest set of cells with at least 80 % of the weight."""
    centres = cell_centres(4.0, 1.0)
    w = np.zeros(16)
    w[[0, 1, 2]] = [0.5, 0.25, 0.25]
    b = describe(w, centres, (0.5, 0.5))
    assert b.cells == 3 and b.mass == pytest.approx(1.0)
    w2 = np.full(16, 1 / 16)
    assert describe(w2, centres, (0.5, 0.5)).cells == 13  # ceil(0.8 * 16)


def _readings(rng: np.random.Generator, k: int, box=(23.5, 11.5)) -> np.ndarray:
    cells = rng.integers(0, 40, size=(k, 2)) + 0.5
    ranges = np.hypot(cells[:, 0] - box[0], cells[:, 1] - box[1]) + rng.normal(0.0, 0.3, k)
    return np.column_stack([cells, ranges])


def test_residual_sums_kept_between_calls_give_the_posterior_of_the_readings_themselves():
    from protocol.mailbox_posterior import ResidualSums, cell_centres, posterior

    rng = np.random.default_rng(3)
    centres = cell_centres(40.0, 1.0)
    h = _readings(rng, 90)
    sums = ResidualSums(centres, 0.5)
    # grown a reading a call, then a window of 40 sliding on (the oldest dropped each call), then a new segment
    calls = [h[:k] for k in range(1, 60)] + [h[k - 40:k] for k in range(60, 90)] + [h[70:75], h[:3]]
    for got in calls:
        want = posterior(got, centres, 0.5, 0.3)
        np.testing.assert_allclose(sums.update(got).posterior(0.3), want, rtol=1e-9, atol=1e-300)
        fresh = ResidualSums(centres, 0.5).update(got)
        np.testing.assert_array_equal(sums.stood, fresh.stood)
        np.testing.assert_allclose(sums.squares, fresh.squares, rtol=1e-12)
    # a stale cache handed other readings of the same length sums them afresh
    other = _readings(rng, 3)
    np.testing.assert_allclose(sums.update(other).posterior(0.3), posterior(other, centres, 0.5, 0.3), rtol=1e-9)


def test_residual_sums_sum_afresh_after_a_window_slid_far():
    from protocol.mailbox_posterior import ResidualSums, cell_centres

    rng = np.random.default_rng(4)
    centres = cell_centres(40.0, 1.0)
    h = _readings(rng, 200)
    sums = ResidualSums(centres, 0.5).update(h[:10])
    for k in range(11, 200):
        sums.update(h[k - 10:k])
    assert sums._dropped < ResidualSums.REBUILD_AFTER  # the subtractions were started over along the way
    np.testing.assert_allclose(sums.squares, ResidualSums(centres, 0.5).update(h[189:199]).squares, rtol=1e-12)
