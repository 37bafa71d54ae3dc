"""`xdrone mission`'s one-line summary: counts with their plurals, and what ended the search."""

from __future__ import annotations

from xdrone.commands.mission import summary_line

REPORT = {"steps": 1, "finds": 1, "refused_moves": 1, "explanations": 1, "wall_time_s": 4.06, "lost_decisions": 1,
          "ended_by": "episodes", "end_line": ""}


def test_one_of_each_reads_singular_and_says_what_ended_it():
    assert summary_line(REPORT) == "1 step, 1 find, 1 refused move, 1 explanation, 4.1 s; ended by episodes"
    assert summary_line(REPORT, faults=True) == ("1 step, 1 find, 1 refused move, 1 explanation, "
                                                 "1 decision lost on the links, 4.1 s; ended by episodes")


def test_many_read_plural_and_the_end_line_follows_when_set():
    report = dict(REPORT, steps=38, finds=0, refused_moves=2, explanations=38, ended_by="step budget",
                  end_line="search ended at step 38: the step budget of 38 is spent")
    assert summary_line(report) == ("38 steps, 0 finds, 2 refused moves, 38 explanations, 4.1 s; ended by step "
                                    "budget (search ended at step 38: the step budget of 38 is spent)")
    assert summary_line(dict(report, ended_by="", end_line="")).endswith("38 explanations, 4.1 s")
