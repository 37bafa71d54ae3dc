"""introspection.claim_check: a claim is confirmed, contradicted or a tie against the truth; precision counts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from introspection.claim_check import claim_scores, verdict
from introspection.contrast import Claim

NAN = math.nan


def test_steps_claims_against_true_steps() -> None:
    """Fewer true steps confirms, more contradicts, equal ties; a move that never found counts as slowest."""
    y, steps = (1, 1, 1, 0), (10.0, 12.0, 10.0, NAN)
    assert verdict(Claim("left", "right", "steps", 2.0), y, steps) == "confirmed"
    assert verdict(Claim("right", "left", "steps", 2.0), y, steps) == "contradicted"
    assert verdict(Claim("left", "forward", "steps", 1.0), y, steps) == "tie"
    assert verdict(Claim("right", "backward", "steps", 3.0), y, steps) == "confirmed"
    assert verdict(Claim("backward", "right", "steps", 3.0), y, steps) == "contradicted"


def test_success_claims_against_true_rates() -> None:
    """A success claim is confirmed by a higher true rate, contradicted by a lower one, a tie at equal rates."""
    y, steps = (0.9, 0.4, 1.0, 1.0), (NAN,) * 4
    assert verdict({"better": "left", "worse": "right", "measure": "success"}, y, steps) == "confirmed"
    assert verdict({"better": "left", "worse": "forward", "measure": "success"}, y, steps) == "contradicted"
    assert verdict({"better": "forward", "worse": "backward", "measure": "success"}, y, steps) == "tie"


def test_precision_overall_and_per_measure() -> None:
    """3 confirmed, 1 contradicted, 1 tie: precision 0.75, ties reported; a decision without claims is counted."""
    y = np.array([[1, 1, 1, 1], [1, 0, 1, 1], [1, 1, 1, 1]], float)
    steps = np.array([[5, 7, 9, 5], [4, NAN, 6, 8], [3, 3, 3, 3]], float)
    claims = [
        [Claim("left", "right", "steps", 2), Claim("forward", "left", "steps", 4)],  # confirmed, contradicted
        [Claim("left", "right", "success", 0.5), Claim("left", "forward", "steps", 2)],  # confirmed, confirmed
        [],
    ]
    doc = claim_scores(claims + [[Claim("left", "backward", "steps", 1)]], np.vstack([y, y[:1]]),
                       np.vstack([steps, steps[:1]]))
    assert doc["decisions"] == 4 and doc["with_claims"] == 3 and doc["share_with_claims"] == pytest.approx(0.75)
    assert doc["all"] == {"claims": 5, "confirmed": 3, "contradicted": 1, "tie": 1, "precision": 0.75}
    assert doc["success"]["precision"] == 1.0 and doc["steps"]["precision"] == pytest.approx(2 / 3)


def test_no_claims_no_precision() -> None:
    """Nothing claimed: precision is None, not 0 or 1."""
    doc = claim_scores([[], []], np.ones((2, 4)), np.ones((2, 4)))
    assert doc["all"]["precision"] is None and doc["share_with_claims"] == 0.0


def test_a_monte_carlo_truth_orders_two_moves_only_beyond_its_own_error() -> None:
    """A truth of mean steps over random outcomes: 2 steps apart with a difference error of 1.4 cannot order the
    moves (a tie); 5 apart orders them either way; an exact truth (error 0) orders any difference."""
    y, steps = (1, 1, 1, 1), (10.0, 12.0, 15.0, 10.0)
    se = (1.0, 1.0, 1.0, 1.0)
    # steps per move in ACTIONS order: left 10, right 12, forward 15, backward 10
    assert verdict(Claim("left", "right", "steps", 2.0), y, steps, se, 64) == "tie"
    assert verdict(Claim("left", "forward", "steps", 5.0), y, steps, se, 64) == "confirmed"
    assert verdict(Claim("forward", "left", "steps", 5.0), y, steps, se, 64) == "contradicted"
    assert verdict(Claim("right", "left", "steps", 2.0), y, steps, (0.0,) * 4) == "contradicted"


def test_a_success_rate_over_repeats_orders_two_moves_only_beyond_its_error() -> None:
    """Rates 0.9 and 0.8 over 16 outcomes each are within twice their error (0.25): a tie; over 1000, ordered."""
    y, steps = (0.9, 0.8, 0.9, 0.9), (NAN,) * 4
    claim = Claim("left", "right", "success", 0.1)  # left 0.9, right 0.8
    assert verdict(claim, y, steps, None, 16) == "tie"
    assert verdict(claim, y, steps, None, 1000) == "confirmed"
    assert verdict(Claim("right", "left", "success", 0.1), y, steps, None, 1000) == "contradicted"


def test_scores_pass_the_truth_error_to_every_claim() -> None:
    """claim_scores with the truth's errors: the claim the truth cannot resolve is a tie, not a contradiction."""
    y = np.ones((1, 4))
    steps = np.array([[10.0, 11.0, 20.0, 10.0]])
    claims = [[Claim("right", "left", "steps", 1.0), Claim("left", "forward", "steps", 10.0)]]
    exact = claim_scores(claims, y, steps)
    assert exact["all"]["contradicted"] == 1 and exact["all"]["confirmed"] == 1
    noisy = claim_scores(claims, y, steps, np.full((1, 4), 1.0), 64)
    assert noisy["all"] == {"claims": 2, "confirmed": 1, "contradicted": 0, "tie": 1, "precision": 1.0}
