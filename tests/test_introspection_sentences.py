"""Explanation sentences: the paper's template, the counterfactual, and the 50-character short forms."""

from __future__ import annotations

import itertools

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
