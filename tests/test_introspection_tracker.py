"""The per-state history tracker: keys, history, purity of `probabilities`, and its errors."""

from __future__ import annotations

import numpy as np
import pytest

from introspection.normalize import HistoryNormalizer


def test_history_is_per_state():
    t = HistoryNormalizer(100.0)
    t.observe((0, 0, 1), [0.0, 10.0, 5.0, 5.0])
    t.observe((9, 9, 9), [-50.0, 50.0, 0.0, 0.0])
    assert t.bounds((0, 0, 1)) == (0.0, 10.0)
    assert t.bounds((9, 9, 9)) == (-50.0, 50.0)
    assert len(t) == 2 and (0, 0, 1) in t and (1, 1, 1) not in t
    assert t.bounds((1, 1, 1)) is None


def test_history_spans_all_vectors_seen_not_just_the_current_one():
    t = HistoryNormalizer(100.0)
    p1 = t.observe("s", [0.0, 10.0, 5.0, 5.0])
    assert p1[1] == pytest.approx(1.0) and p1[0] == pytest.approx(0.0)
    t.observe("s", [-10.0, 20.0, 0.0, 0.0])
    # The same first vector now sits in the middle of the history [-10, 20].
    p = t.probabilities("s", [0.0, 10.0, 5.0, 5.0])
    assert 0.0 < p[0] < p[2] < p[1] < 1.0


def test_probabilities_is_pure_and_observe_records():
    t = HistoryNormalizer(100.0)
    t.observe("s", [0.0, 1.0, 2.0, 3.0])
    t.probabilities("s", [-100.0, 0.0, 0.0, 100.0])
    assert t.bounds("s") == (0.0, 3.0)
    t.observe("s", [-100.0, 0.0, 0.0, 100.0])
    assert t.bounds("s") == (-100.0, 100.0)


def test_list_and_array_states_are_the_same_key():
    t = HistoryNormalizer(100.0)
    t.observe([1, 2, 3], [0.0, 1.0, 2.0, 3.0])
    assert (1, 2, 3) in t and np.array([1, 2, 3]) in t


@pytest.mark.parametrize("q, match", [
    ([1.0, 2.0, 3.0], "4 Q-values"),
    ([[1.0, 2.0, 3.0, 4.0]], "4 Q-values"),
    ([1.0, np.nan, 3.0, 4.0], "finite"),
    ([1.0, np.inf, 3.0, 4.0], "finite"),
])
def test_bad_q_vectors_are_rejected_and_do_not_touch_history(q, match):
    t = HistoryNormalizer(100.0)
    with pytest.raises(ValueError, match=match):
        t.observe("s", q)
    assert "s" not in t


def test_unhashable_state_is_rejected():
    with pytest.raises(ValueError, match="hashable"):
        HistoryNormalizer(100.0).observe({"x": 1}, [0.0] * 4)


@pytest.mark.parametrize("kwargs", [dict(r_max=0.0), dict(r_max=100.0, sigma=2.0), dict(r_max=100.0, b=100.0)])
def test_bad_parameters_are_rejected(kwargs):
    with pytest.raises(ValueError):
        HistoryNormalizer(**kwargs)


def test_equal_q_values_at_a_state_with_history_give_equal_probabilities():
    t = HistoryNormalizer(100.0)
    t.observe("s", [0.0, 10.0, 0.0, 0.0])
    p = t.observe("s", [5.0, 5.0, 5.0, 5.0])
    assert len(set(p.tolist())) == 1


def test_overflowing_spread_is_rejected_not_turned_into_nan():
    t = HistoryNormalizer(100.0)
    with pytest.raises(ValueError, match="too wide"):
        t.observe("s", [-1e308, 1e308, 0.0, 0.0])
    assert "s" not in t
