"""Every success estimator passes one shared suite, and each gives the known answer on a hand-made case."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from introspection.estimators import DEFAULT, ESTIMATORS, METHODS, Estimate, SuccessEstimator, check_method, make_estimator
from protocol.decision import Decision, Estimates

CARRIED = Estimates(rollout_success=(0.9, 0.2, 0.6, 0.0), rollout_steps=(8.0, 30.0, 12.0, math.nan),
                    rollout_spread=(0.01, 0.02, 0.0, 0.0), rollout_candidates=3, q_bounds=(0.0, 100.0),
                    training_visits=5, memory=(0.25, 0.5, 0.75, 1.0), learned=(0.1, 0.2, 0.3, 0.4))
DECISION = Decision(step=3, action=0, q=(100.0, 10.0, 1.0, -5.0), r_max=100.0, task=0, obs_mode=1, x_cell=4,
                    y_cell=5, distance_bin=9, last_change=3, prev_action=2, estimates=CARRIED)
CARRIED_ONLY = {"rollout", "paper-training", "memory", "learned"}


@pytest.mark.parametrize("name", METHODS)
def test_every_estimator_follows_the_interface(name: str) -> None:
    """Four probabilities in [0, 1], the same answer twice after a reset, None only where nothing is carried."""
    est = make_estimator(name)
    assert isinstance(est, SuccessEstimator) and est.name == name and est.summary
    first = est.estimate(DECISION)
    assert isinstance(first, Estimate) and len(first.success) == 4
    assert all(0.0 <= p <= 1.0 for p in first.success)
    est.reset()
    assert est.estimate(DECISION) == first
    bare = dataclasses.replace(DECISION, estimates=Estimates())
    assert (est.estimate(bare) is None) == (name in CARRIED_ONLY)


def test_the_default_is_the_rollout_and_names_are_checked() -> None:
    """The station's default is listed; an unknown name says which ones exist."""
    assert DEFAULT == "rollout" and DEFAULT in ESTIMATORS
    with pytest.raises(ValueError, match="choose one of rollout, paper"):
        check_method("oracle")


def test_paper_on_a_first_visit_maps_best_to_one_and_worst_to_zero() -> None:
    """Eq. 3 on one visit: the extremes are the current Q-values, whatever they are."""
    e = make_estimator("paper").estimate(DECISION)
    assert e.success[0] == 1.0 and e.success[3] == 0.0
    # a second, lower visit of the same state widens the history: the first maximum now reads below 1
    e2 = make_estimator("paper")
    e2.estimate(dataclasses.replace(DECISION, q=(200.0, 10.0, 1.0, -5.0)))
    assert e2.estimate(DECISION).success[0] < 1.0


def test_paper_training_uses_the_carried_extremes() -> None:
    """Bounds (0, 100), R_M 100, b 1: Q 100 -> 1, Q 10 -> 0.5 log10(0.109) + 1, below the bounds widen them."""
    e = make_estimator("paper-training").estimate(dataclasses.replace(DECISION, q=(100.0, 10.0, 1.0, 0.0)))
    assert e.success[0] == pytest.approx(1.0)
    assert e.success[1] == pytest.approx(0.5 * math.log10(10.9 / 100) + 1)
    assert e.success[3] == pytest.approx(0.0)
    wide = make_estimator("paper-training").estimate(dataclasses.replace(DECISION, q=(100.0, 10.0, 1.0, -100.0)))
    assert wide.success[3] == pytest.approx(0.0) and wide.success[1] > e.success[1]  # 10 now sits further from the minimum


def test_raw_is_eq2_on_q_itself() -> None:
    """Q = R_M reads 1, R_M / 10 reads 0.5, R_M / 100 and anything below 0 read 0."""
    e = make_estimator("raw").estimate(DECISION)
    assert e.success == pytest.approx((1.0, 0.5, 0.0, 0.0))


@pytest.mark.parametrize("name, field", [("memory", "memory"), ("learned", "learned"), ("rollout", "rollout_success")])
def test_carried_estimates_are_read_as_sent(name: str, field: str) -> None:
    """What the pilot computed is what the station shows."""
    assert make_estimator(name).estimate(DECISION).success == getattr(CARRIED, field)


def test_rollout_steps_and_uncertainty_say_when_actions_are_about_equal() -> None:
    """Steps come with the rollout; two estimates within their combined error are not ordered."""
    e = make_estimator("rollout").estimate(DECISION)
    assert e.steps[:3] == (8.0, 30.0, 12.0) and math.isnan(e.steps[3])
    assert not e.about_equal(0, 1)
    close = Estimate((0.90, 0.89, 0.5, 0.5), spread=(0.01, 0.01, 0.0, 0.0))
    assert close.about_equal(0, 1) and not close.about_equal(0, 2)
    with pytest.raises(ValueError, match="4 probabilities"):
        Estimate((0.5, 1.5, 0.0, 0.0))
    assert np.isnan(Estimate((0.1,) * 4).steps).all()
