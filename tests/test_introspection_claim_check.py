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
