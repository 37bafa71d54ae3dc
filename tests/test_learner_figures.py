"""The reproduction's probability figure: drawn from the agents' probe logs, and a clear figure when there are none."""

from __future__ import annotations

import csv
import warnings

from learner.experiments.figures import probability_figure
from protocol.actions import P_COLUMNS


def _problog(path, rows):
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "episode", "probe", *P_COLUMNS])
        w.writerows(rows)
    return path


def test_a_figure_of_two_agents_is_written(tmp_path):
    logs = [_problog(tmp_path / f"a{k}.csv", [(s, 0, "bottom_right", 0.5, 0.6, 0.7, 0.8 - k / 10) for s in (100, 200, 300)])
            for k in range(2)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a legend without lines, or any other matplotlib complaint, fails here
        out = probability_figure(logs, "bottom_right", "t", tmp_path / "f.png")
    assert out.stat().st_size > 5000


def test_a_run_too_short_to_log_still_gives_a_figure_without_warnings(tmp_path):
    # One probe row (a run that ended right after its learning start): nothing to draw a curve from.
    logs = [_problog(tmp_path / "a.csv", [(100, 0, "bottom_right", 0.5, 0.6, 0.7, 0.8)])]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = probability_figure(logs, "bottom_right", "t", tmp_path / "f.png")
    assert out.exists() and out.stat().st_size > 0
