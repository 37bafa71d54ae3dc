"""Fidelity scores on cases whose answer is known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from introspection import metrics as m


def test_brier_and_skill() -> None:
    """The base rate has skill 0, a perfect estimate skill 1, a confident wrong one negative skill."""
    y = np.array([1, 1, 1, 0.0])
    assert m.brier(y, y) == 0.0
    assert m.base_rate_brier(y) == pytest.approx(0.1875)
    assert m.brier_skill(np.full(4, 0.75), y) == pytest.approx(0.0)
    assert m.brier_skill(y, y) == pytest.approx(1.0)
    assert m.brier_skill(1 - y, y) < 0
    assert m.brier_skill(np.full(3, 0.5), np.ones(3)) is None


def test_ece_is_the_weighted_gap_per_bin() -> None:
    """Two bins: 0.1 said where 0 % happen, 0.9 where 100 %: ECE 0.1; a calibrated 0.5 bin: 0."""
    p = np.array([0.1, 0.1, 0.9, 0.9])
    y = np.array([0, 0, 1, 1.0])
    assert m.ece(p, y) == pytest.approx(0.1)
    assert m.ece(np.full(4, 0.5), np.array([0, 1, 0, 1.0])) == pytest.approx(0.0)
    mp, my, n = m.reliability(p, y)
    assert n.sum() == 4 and np.nansum(n * my) == 2


def test_auroc() -> None:
    """Perfect ranking 1, reversed 0, all ties 0.5, undefined with one kind of outcome."""
    y = np.array([0, 0, 1, 1.0])
    assert m.auroc(np.array([0.1, 0.2, 0.8, 0.9]), y) == 1.0
    assert m.auroc(np.array([0.9, 0.8, 0.2, 0.1]), y) == 0.0
    assert m.auroc(np.full(4, 0.3), y) == 0.5
    assert m.auroc(np.array([0.1, 0.9]), np.ones(2)) is None
    # fractional outcomes are weights: the half success at 0.7 beats the failure at 0.2 (0.5 x 1)
    # and ties its own half failure (0.5 x 0.5 x 0.5), out of 0.5 x 1.5 pairs
    assert m.auroc(np.array([0.2, 0.7]), np.array([0.0, 0.5])) == pytest.approx(0.625 / 0.75)


def test_spearman_per_state() -> None:
    """Same order 1, reversed -1, a flat estimate 0; states whose outcomes do not vary are left out."""
    y = np.array([[0, 0.2, 0.6, 1.0], [1, 1, 1, 1.0]])
    assert m.spearman_per_state(y, y) == pytest.approx(1.0)
    assert m.spearman_per_state(-y, y) == pytest.approx(-1.0)
    assert m.spearman_per_state(np.ones_like(y), y) == 0.0
    assert m.spearman_per_state(y[1:], y[1:]) is None


def test_ordering_agreement_checks_the_claims_against_the_truth() -> None:
    """Pairs with the chosen action are counted where the true gap is >= 10 points; ties are wrong."""
    y = np.array([[1.0, 0.0, 0.95, 0.5]])
    chosen = np.array([0])
    # truth: 0 beats 1 (gap 1) and 3 (0.5); vs 2 the gap 0.05 is not counted
    assert m.ordering_agreement(np.array([[0.9, 0.1, 0.99, 0.4]]), y, chosen) == (1.0, 2)
    assert m.ordering_agreement(np.array([[0.5, 0.6, 0.5, 0.5]]), y, chosen) == (0.0, 2)
    assert m.ordering_agreement(y, y, np.array([2]))[0] == 1.0
    assert m.ordering_agreement(np.ones((1, 4)), np.ones((1, 4)), chosen) == (None, 0)


def test_steps_mae_ignores_unknown() -> None:
    """Only pairs where both step counts are known are averaged."""
    assert m.steps_mae(np.array([10, np.nan, 5.0]), np.array([12, 3, np.nan])) == 2.0
    assert m.steps_mae(np.array([np.nan]), np.array([1.0])) is None
