"""Explanation sentences: the paper's template, the counterfactual, and the 50-character short forms."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from introspection.sentences import (
    explain_all,
    explain_choice,
    explain_why_not,
    percent,
    runner_up,
    short_choice,
    short_why_not,
)

# left, right, forward, backward: the paper's episodic bottom-right example.
P = [0.97, 0.88, 0.96, 0.87]


def test_paper_sentence_against_the_runner_up():
    assert explain_choice(P, "left") == (
        "I moved left because it has a success probability of 97 %, "
        "whereas moving forward only has a success probability of 96 %")


def test_counterfactual_uses_the_paper_template():
    assert explain_why_not(P, 0, "right") == (
        "I moved left because it has a success probability of 97 %, "
        "whereas moving right only has a success probability of 88 %")


def test_counterfactual_when_the_alternative_was_as_good_or_better():
    assert explain_why_not(P, "right", "left").startswith("Moving left would have been better: it has a success probability of 97 %")
    assert "as good" in explain_why_not([0.5, 0.5, 0.1, 0.1], "left", "right")
    with pytest.raises(ValueError, match="did move left"):
        explain_why_not(P, "left", "left")


def test_ties_and_worse_choices_never_claim_superiority():
    tie = explain_choice([0.9, 0.9, 0.9, 0.9], "forward")
    assert "same success probability of 90 %" in tie and "only" not in tie
    worse = explain_choice(P, "backward")
    assert worse.startswith("I moved backward although it has a success probability of only 87 %")
    # Comparisons use the rounded numbers shown: 0.971 and 0.969 both read 97 %.
    assert "same" in explain_choice([0.971, 0.969, 0.1, 0.1], "left")


def test_short_forms():
    assert short_choice(P, "left") == "Left 97% > forward 96%"
    assert short_choice(P, "left", step=12) == "#12 Left 97% > forward 96%"
    assert short_choice([0.9] * 4, "right") == "Right 90% = left 90%"
    assert short_choice(P, "right") == "Right 88% < left 97%"
    assert short_why_not(P, "left", "right", step=3) == "#3 Why not right? 88% < left 97%"


def test_short_forms_fit_a_statustext_for_every_combination():
    for probs in ([1.0] * 4, [0.0] * 4, [1.0, 0.0, 0.5, 0.05]):
        for c, o in itertools.permutations(range(4), 2):
            assert len(short_choice(probs, c, step=16_777_216)) <= 50
            assert len(short_why_not(probs, c, o, step=16_777_216)) <= 50


def test_long_text_lists_every_move():
    text = explain_all(P, "left", step=7)
    assert text.startswith("Step 7: I moved left because")
    for name in ("right 88 %", "backward 87 %", "forward only has a success probability of 96 %"):
        assert name in text


def test_percent_rounds_halves_up_and_runner_up_breaks_ties_by_index():
    assert percent(0.975) == 98 and percent(0.0) == 0 and percent(1.0) == 100
    assert runner_up([0.5, 0.9, 0.9, 0.1], 0) == 1


@pytest.mark.parametrize("probs, action, match", [
    (P, "up", "unknown action"),
    (P, 4, "unknown action index"),
    (P, -1, "unknown action index"),
    ([0.5, 0.5, 0.5], 0, "4 probabilities"),
    ([0.5, 0.5, 0.5, 1.5], 0, r"\[0, 1\]"),
    ([0.5, 0.5, 0.5, float("nan")], 0, r"\[0, 1\]"),
])
def test_bad_input_is_rejected(probs, action, match):
    with pytest.raises(ValueError, match=match):
        explain_choice(probs, action)


# -- honest sentences from any estimator ---------------------------------------------------------

from introspection.estimators import Estimate  # noqa: E402
from introspection.sentences import (honest_all, honest_choice, honest_short, honest_short_why_not,  # noqa: E402
                                     honest_why_not)


NAN = float("nan")


def test_honest_sentence_orders_only_what_the_estimate_supports() -> None:
    """Better on success: the paper's words with the foils' outcomes; within the uncertainty: no order; worse: flagged."""
    better = Estimate((0.97, 0.88, 0.5, 0.1), steps=(11.0, 20.0, 30.0, NAN))
    assert honest_choice(better, 0) == ("I moved left because it has a success probability of 97 %, about 11 steps "
                                        "to the mailbox, whereas moving right only has 88 %, forward 50 % and backward 10 %")
    close = Estimate((0.97, 0.96, 0.5, 0.1))
    assert honest_choice(close, 0) == "I moved left: 97 % success; right is about as good; forward only has 50 %, backward 10 %"
    noisy = Estimate((0.90, 0.80, 0.5, 0.1), spread=(0.05, 0.05, 0.0, 0.0))
    assert "right is about as good" in honest_choice(noisy, 0)
    worse = Estimate((0.94, 0.20, 0.96, 0.1))
    assert honest_choice(worse, 0) == ("I moved left: 94 % success; right only has 20 %, backward 10 %, "
                                       "although moving forward has a higher success probability (96 %)")


def test_equal_success_is_contrasted_on_steps_and_seconds() -> None:
    """All moves certain: the text compares expected steps (and seconds), names the quick and the slow moves."""
    e = Estimate((1.0, 1.0, 1.0, 1.0), steps=(18.0, 16.2, 16.4, 20.0))
    assert honest_all(e, 2, step=97, seconds_per_move=2.0) == (
        "Step 97: I moved forward: 100 % success, about 16 steps (33 s) to the mailbox; right is as quick; "
        "left would take about 2 steps more, backward about 4 steps.")
    same = Estimate((1.0, 1.0, 1.0, 1.0), steps=(5.0, 7.0, 3.0, 5.0))
    assert honest_choice(same, 2) == "I moved forward: 100 % success, about 3 steps to the mailbox; left or backward would take about 2 steps more, right about 4 steps"


def test_a_quicker_alternative_is_flagged_in_words() -> None:
    """A move about 2 steps quicker is named with "although", in the long and the short form."""
    e = Estimate((1.0, 1.0, 1.0, 1.0), steps=(18.0, 16.0, 17.6, 20.0))
    text = honest_choice(e, 0)
    assert text.endswith("although moving right would have been about 2 steps quicker")
    assert "backward would take about 2 steps more" in text and "forward" not in text.split("although")[1]
    assert honest_short(e, 0, step=5) == "#5 Left 100% 18st: rt -2!, fwd same, back +2"


def test_numbers_and_plurals_read_right() -> None:
    """1 step, 2 steps; one move "is", two "are"; never "about 1 steps"."""
    e = Estimate((1.0, 1.0, 1.0, 1.0), steps=(1.0, 2.0, 1.2, 3.0))
    text = honest_all(e, 0, seconds_per_move=1.5)
    assert "about 1 step (2 s) to the mailbox" in text and "forward is as quick" in text
    assert "right would take about 1 step more, backward about 2 steps" in text
    assert "1 steps" not in text
    two = Estimate((1.0, 1.0, 1.0, 1.0), steps=(4.0, 4.2, 4.1, 9.0))
    assert "forward and right are as quick" in honest_choice(two, 0)


def test_long_text_no_longer_carries_the_paper_figure() -> None:
    """The paper's figure is shown beside the text (console, records), not appended to it."""
    e = Estimate((0.97, 0.88, 0.5, 0.1), steps=(11.0, 20.0, 30.0, NAN))
    text = honest_all(e, 0, step=12)
    assert text.startswith("Step 12: I moved left") and "paper" not in text


def test_honest_counterfactuals_and_short_forms() -> None:
    """Why-not answers say the measure that differs; short forms stay within one STATUSTEXT and say the same."""
    e = Estimate((0.94, 0.20, 0.96, 0.955), steps=(30.0, NAN, 12.0, 13.0))
    assert honest_why_not(e, 0, 2).startswith("Moving forward had a higher estimated success: 96 %, about 12 steps")
    assert honest_why_not(e, 0, 1).startswith("Moving right has a success probability of 20 %")
    assert honest_why_not(e, 0, 3).startswith("Moving backward would have been about 17 steps quicker")
    assert honest_why_not(e, 2, 3).startswith("Moving backward would have taken about 1 step more")
    short = honest_short(e, 0, step=123456)
    assert short == "#123456 Left 94% 30st: fwd 96%!, rt 20%, back -17!" and len(short) <= 50
    assert honest_short_why_not(e, 0, 2, step=7) == "#7 Why not forward? 96% > left 94%"
    assert honest_short_why_not(e, 0, 3, step=7) == "#7 Why not backward? 17 steps quicker than left"
    with pytest.raises(ValueError, match="did move"):
        honest_why_not(e, 1, 1)


@pytest.mark.parametrize("seed", range(40))
def test_short_form_always_fits_one_statustext(seed: int) -> None:
    """Any estimate and any step number: the short form fits 50 characters."""
    rng = np.random.default_rng(seed)
    p = rng.choice([0.0, 0.5, 0.97, 1.0], size=4) if seed % 2 else rng.random(4)
    steps = np.where(rng.random(4) < 0.2, NAN, rng.integers(1, 150, size=4).astype(float))
    e = Estimate(tuple(p), steps=tuple(steps), spread=tuple(rng.random(4) * 0.05))
    for c in range(4):
        assert len(honest_short(e, c, step=int(rng.integers(0, 10**9)))) <= 50
