"""introspection.contrast: which move beats which, on which measure, and the claims a text makes."""

from __future__ import annotations

import math

import pytest

from introspection.contrast import STEP_MARGIN, best_other, compare, contrast
from introspection.estimators import Estimate

NAN = math.nan


def test_success_is_compared_first_then_steps() -> None:
    """A clear success gap decides; within the uncertainty the expected steps decide; under the margin, no order."""
    e = Estimate((0.97, 0.80, 0.97, 0.97), steps=(10.0, 5.0, 12.0, 10.5))
    assert (compare(e, 0, 1).measure, compare(e, 0, 1).relation) == ("success", ">")  # 5 steps quicker does not matter
    assert (compare(e, 0, 2).measure, compare(e, 0, 2).relation) == ("steps", ">")
    assert compare(e, 0, 2).difference == pytest.approx(2.0)
    assert compare(e, 0, 3).relation == "~"  # 0.5 steps: under STEP_MARGIN
    assert compare(e, 2, 0).relation == "<"


def test_uncertainty_widens_about_equal() -> None:
    """The same 10-point gap is an order with no spread and none with a wide one."""
    sure = Estimate((0.9, 0.8, 0.1, 0.1))
    unsure = Estimate((0.9, 0.8, 0.1, 0.1), spread=(0.05, 0.05, 0.0, 0.0))
    assert compare(sure, 0, 1).relation == ">" and compare(unsure, 0, 1).relation == "~"
    assert compare(unsure, 0, 1).stderr == pytest.approx(math.hypot(0.05, 0.05))


def test_best_alternative_is_the_quickest_of_the_most_likely() -> None:
    """Not list order: among moves about as likely as the best, the quickest."""
    e = Estimate((1.0, 1.0, 1.0, 1.0), steps=(18.0, 20.0, 16.0, 17.0))
    assert best_other(e, 0) == 2
    assert best_other(e, 2) == 3
    assert best_other(Estimate((0.5, 0.6, 0.9, 0.2)), 2) == 1


def test_claims_list_every_stated_order_with_the_better_move_first() -> None:
    """One claim per order the text states; "as quick" claims nothing."""
    e = Estimate((1.0, 1.0, 1.0, 0.5), steps=(16.0, 16.3, 18.0, 20.0))
    claims = [c.as_dict() for c in contrast(e, 0).claims]
    assert {"better": "left", "worse": "forward", "measure": "steps", "difference": 2.0, "stderr": None} in claims
    assert any(c["worse"] == "backward" and c["measure"] == "success" and c["difference"] == 0.5 for c in claims)
    assert not any("right" in (c["better"], c["worse"]) for c in claims)
    assert len(claims) == 2


def test_flag_when_another_move_is_clearly_better() -> None:
    """Flagged when any move beats the chosen one on either measure; not when it is only as good."""
    quicker = Estimate((1.0, 1.0, 1.0, 1.0), steps=(18.0, 16.0, 18.0, 18.0))
    k = contrast(quicker, 0)
    assert k.flagged and [c.other for c in k.beaten_by] == [1]
    assert k.claims[0].as_dict()["better"] == "right"
    likelier = Estimate((0.6, 0.9, 0.6, 0.6))
    assert contrast(likelier, 0).flagged
    assert not contrast(Estimate((1.0, 1.0, 1.0, 1.0), steps=(18.0, 17.5, 18.0, 18.0)), 0).flagged


@pytest.mark.parametrize("gap", [STEP_MARGIN, 2.0, 5.0])
def test_every_decision_with_a_quicker_move_is_flagged(gap: float) -> None:
    """At least STEP_MARGIN steps quicker by the estimate itself: always flagged, and a claim says so."""
    for chosen in range(4):
        steps = [10.0 + gap] * 4
        other = (chosen + 1) % 4
        steps[other] = 10.0
        k = contrast(Estimate((1.0,) * 4, steps=tuple(steps)), chosen)
        assert k.flagged
        assert any(c.measure == "steps" and c.worse == k_name(chosen) for c in k.claims)


def k_name(i: int) -> str:
    from protocol.actions import ACTIONS

    return ACTIONS[i]


def test_steps_unknown_falls_back_to_no_order() -> None:
    """Success about equal and no expected steps: the moves are about as good, no claim."""
    e = Estimate((0.99, 0.99, 0.99, 0.99))
    assert contrast(e, 0).claims == ()
    assert not contrast(e, 0).flagged
    assert compare(Estimate((1.0, 1.0, 0.2, 0.2), steps=(3.0, NAN, 5.0, 5.0)), 0, 1).relation == "~"


def test_random_outcomes_need_a_sure_order_for_a_quicker_claim() -> None:
    """2 steps quicker on average, but sooner in only 60 % of the paired outcomes: no claim; in 95 %: a claim."""
    steps = (18.0, 16.0, 18.0, 18.0)
    unsure = [[0.5] * 4 for _ in range(4)]
    unsure[1][0], unsure[0][1] = 0.6, 0.4
    e = Estimate((1.0,) * 4, steps=steps, steps_order=tuple(map(tuple, unsure)))
    assert compare(e, 0, 1).relation == "~" and not contrast(e, 0).flagged
    sure = [row[:] for row in unsure]
    sure[1][0], sure[0][1] = 0.95, 0.05
    e2 = Estimate((1.0,) * 4, steps=steps, steps_order=tuple(map(tuple, sure)))
    assert compare(e2, 0, 1).relation == "<" and contrast(e2, 0).flagged
    assert compare(e2, 1, 0).relation == ">"


def test_the_order_threshold_is_the_measured_one() -> None:
    """A pairwise share just under ORDER_CONFIDENCE (0.65, measured in flight) claims nothing; at it, a claim."""
    from introspection.contrast import ORDER_CONFIDENCE

    assert ORDER_CONFIDENCE == 0.65
    steps = (18.0, 16.0, 18.0, 18.0)
    for share, relation in ((ORDER_CONFIDENCE - 0.01, "~"), (ORDER_CONFIDENCE, "<")):
        order = [[0.5] * 4 for _ in range(4)]
        order[1][0], order[0][1] = share, 1 - share
        assert compare(Estimate((1.0,) * 4, steps=steps, steps_order=tuple(map(tuple, order))), 0, 1).relation == relation
