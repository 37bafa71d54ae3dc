"""The success-probability transform and the per-state history normalisation (properties and units)."""

from __future__ import annotations


import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from introspection.normalize import HistoryNormalizer, default_b, normalize_history, normalize_q
from introspection.transform import success_probability

q_value = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)
q_vector = st.lists(q_value, min_size=4, max_size=4)
history = st.lists(q_vector, min_size=1, max_size=20)
r_max = st.sampled_from([1.0, 2.0, 100.0, 101.0])
sigma = st.floats(min_value=0.0, max_value=0.5)


def test_transform_known_values():
    # 0.5 * log10(1) + 1 = 1; 0.5 * log10(0.1) + 1 = 0.5; 0.5 * log10(0.01) + 1 = 0.
    p = success_probability(np.array([100.0, 10.0, 1.0, 0.1]), 100.0)
    np.testing.assert_allclose(p, [1.0, 0.5, 0.0, 0.0], atol=1e-12)
    assert success_probability(100.0, 100.0, sigma=0.2) == pytest.approx(0.8)


def test_transform_is_vectorised_over_states_and_actions():
    q = np.array([[100.0, 10.0], [50.0, 1.0], [0.0, 100.0]])
    p = success_probability(q, 100.0)
    assert p.shape == (3, 2)
    assert p[2, 0] == 0.0  # Qn = 0 is the limit log10 -> -inf
    np.testing.assert_allclose(p[0], [1.0, 0.5])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0])
def test_transform_rejects_unnormalised_values(bad):
    with pytest.raises(ValueError):
        success_probability(np.array([1.0, bad]), 100.0)


@pytest.mark.parametrize("r, s", [(0.0, 0.0), (-1.0, 0.0), (np.nan, 0.0), (100.0, 1.5), (100.0, -0.1)])
def test_transform_rejects_bad_parameters(r, s):
    with pytest.raises(ValueError):
        success_probability(np.array([1.0]), r, s)


@settings(max_examples=200, deadline=None)
@given(history, r_max, sigma)
def test_probability_in_unit_interval(hist, r, s):
    tracker = HistoryNormalizer(r, s)
    for q in hist:
        p = tracker.observe("s", q)
        assert np.all(p >= 0.0) and np.all(p <= 1.0)


@settings(max_examples=200, deadline=None)
@given(history, q_vector, r_max, sigma)
def test_probability_non_decreasing_in_q(hist, q, r, s):
    tracker = HistoryNormalizer(r, s)
    for h in hist:
        tracker.observe("s", h)
    p = tracker.probabilities("s", q)
    order = np.argsort(q, kind="stable")
    assert np.all(np.diff(p[order]) >= -1e-12)


@settings(max_examples=200, deadline=None)
@given(history, r_max, sigma)
def test_history_max_maps_to_one_minus_sigma_and_min_to_zero(hist, r, s):
    tracker = HistoryNormalizer(r, s)
    for q in hist:
        tracker.observe("s", q)
    lo, hi = tracker.bounds("s")
    assume(hi - lo > 1e-6 * max(1.0, abs(hi), abs(lo)))
    # A vector holding both extremes (it lies within the history, so the bounds do not move).
    p = tracker.probabilities("s", [hi, lo, lo, hi])
    assert p[0] == pytest.approx(1.0 - s, abs=1e-9)
    assert p[1] == pytest.approx(0.0, abs=1e-9)


# Multiples of 1/16 add exactly in float64, so a shifted history is the same history shifted:
# any difference in P is then the method's, not rounding's (a spread of 1e-120 vanishes at +1).
exact = st.integers(min_value=-160_000, max_value=160_000).map(lambda i: i / 16)
exact_history = st.lists(st.lists(exact, min_size=4, max_size=4), min_size=1, max_size=20)


@settings(max_examples=200, deadline=None)
@given(exact_history, exact, r_max, sigma)
def test_invariant_to_a_constant_added_to_the_history(hist, c, r, s):
    a, b = HistoryNormalizer(r, s), HistoryNormalizer(r, s)
    for q in hist:
        pa = a.observe("s", q)
        pb = b.observe("s", [v + c for v in q])
        np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-9)


def test_small_b_maps_minimum_to_zero_and_larger_b_lifts_it():
    q = np.array([-5.0, 0.0, 5.0, 10.0])
    for b in (1e-6, 1e-3, 1.0):  # R_M = 100: any b <= R_M / 100 gives P(min) = 0
        assert success_probability(normalize_q(q, -5, 10, 100.0, b), 100.0)[0] == 0.0
    assert success_probability(normalize_q(q, -5, 10, 100.0, 10.0), 100.0)[0] == pytest.approx(0.5)
    assert default_b(100.0) == 1.0


def test_normalize_maps_history_onto_b_to_r_max():
    qn = normalize_q(np.array([-3.0, 1.0, 7.0]), -3.0, 7.0, 100.0, 1.0)
    np.testing.assert_allclose(qn, [1.0, 1.0 + 4 * 99 / 10, 100.0])


def test_degenerate_history_gives_equal_probabilities_of_one_minus_sigma():
    tracker = HistoryNormalizer(100.0, sigma=0.1)
    p = tracker.observe((1, 2, 3), [4.2, 4.2, 4.2, 4.2])
    np.testing.assert_allclose(p, [0.9] * 4)
    assert tracker.degenerate((1, 2, 3))
    # Once a spread is seen, 4.2 is the history maximum and 0.0 the minimum.
    tracker.observe((1, 2, 3), [0.0, 0.0, 0.0, 0.0])
    assert not tracker.degenerate((1, 2, 3))
    np.testing.assert_allclose(tracker.probabilities((1, 2, 3), [4.2] * 4), [0.9] * 4)
    np.testing.assert_allclose(tracker.probabilities((1, 2, 3), [0.0] * 4), [0.0] * 4)


def test_normalize_history_whole_run_and_running():
    q = np.array([[0.0, 1.0], [2.0, -2.0]])
    whole = normalize_history(q, 100.0)
    np.testing.assert_allclose(whole[0], [1.0 + 2 * 99 / 4, 1.0 + 3 * 99 / 4])
    running = normalize_history(q, 100.0, running=True)
    np.testing.assert_allclose(running[0], [1.0, 100.0])  # only row 0 seen so far
    np.testing.assert_allclose(running[1], whole[1])
    with pytest.raises(ValueError):
        normalize_history(np.zeros(4), 100.0)


def test_normalize_q_rejects_values_outside_bounds():
    with pytest.raises(ValueError, match="within"):
        normalize_q([11.0], 0.0, 10.0, 100.0)
    with pytest.raises(ValueError, match="Qmax"):
        normalize_q([1.0], 5.0, 0.0, 100.0)
    with pytest.raises(ValueError, match="b must"):
        normalize_q([1.0], 0.0, 10.0, 100.0, b=0.0)


@settings(max_examples=200, deadline=None)
@given(history, q_vector, r_max, sigma)
def test_tracker_agrees_with_the_vectorised_functions(hist, q, r, s):
    """The tracker's per-vector fast path computes what normalize_q + success_probability compute."""
    tracker = HistoryNormalizer(r, s)
    for h in hist:
        tracker.observe("s", h)
    lo, hi = min(tracker.bounds("s")[0], min(q)), max(tracker.bounds("s")[1], max(q))
    expected = success_probability(normalize_q(q, lo, hi, r, tracker.b), r, s)
    np.testing.assert_allclose(tracker.probabilities("s", q), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tracker.normalize("s", q), normalize_q(q, lo, hi, r, tracker.b), rtol=1e-15)
