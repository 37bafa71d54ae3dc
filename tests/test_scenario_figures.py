"""The figures say what they plot: path.png's panels and the reproduction's legend beside its line ends."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from introspection.replay import replay_log
from synthetic import write_log


def explanations(tmp_path, n: int = 12):
    return replay_log(write_log(tmp_path / "f.tlog", n)).explanations


def test_without_expected_steps_the_panels_show_success_and_say_so(tmp_path):
    from xdrone.scenario.figure import arrow_opacity, estimate_panel

    ex = explanations(tmp_path)
    title, ylabel, values = estimate_panel(ex)
    method = ex[0].method
    assert f"success probability per move\n({method} estimate" in title and ylabel == "success probability (%)"
    assert np.allclose(values, [np.array(e.probabilities) * 100 for e in ex])
    alpha, what = arrow_opacity(ex)
    assert what == "arrow opacity: success probability of the move" and alpha.shape == (len(ex),)


def with_steps(e, steps):
    """An explanation whose estimate gives these expected steps and 100 % success for every move (as the default
    estimate does on an open search)."""
    from types import SimpleNamespace

    return replace(e, estimate=SimpleNamespace(steps=tuple(steps)), probabilities=(1.0, 1.0, 1.0, 1.0),
                   method="rollout")


def test_with_expected_steps_the_opacity_shows_how_clear_the_choice_was(tmp_path):
    from xdrone.scenario.figure import MARGIN_STEPS, arrow_opacity, estimate_panel

    ex = explanations(tmp_path, 3)
    # chosen move expected 3 steps sooner than the next best; then as quick as another; then 1 step sooner
    rows = []
    for e, margin in zip(ex, (MARGIN_STEPS, 0.0, 1.0)):
        steps = [20.0 + margin + 5] * 4
        steps[e.decision.action] = 20.0
        steps[(e.decision.action + 1) % 4] = 20.0 + margin
        rows.append(with_steps(e, steps))
    alpha, what = arrow_opacity(rows)
    assert "expected steps saved over the next best move" in what
    assert alpha[0] == 1.0 and alpha[1] == min(alpha) and alpha[1] < alpha[2] < alpha[0]
    title, ylabel, values = estimate_panel(rows)
    # the success probabilities are flat 100 %: the panel plots the steps instead, and its title says which
    assert title.startswith("expected steps to the find per move\n(rollout estimate") and "100 %" in title
    assert ylabel == "expected steps to the find" and values[0][ex[0].decision.action] == 20.0


def test_mission_figure_is_written(tmp_path):
    from xdrone.scenario.figure import mission_figure

    tlog = write_log(tmp_path / "f.tlog", 10)
    out = mission_figure(tlog, 40.0, tmp_path / "path.png", "t")
    assert out is not None and out.stat().st_size > 10_000


def test_reproduce_legend_does_not_cover_the_line_ends():
    import matplotlib.pyplot as plt

    from learner.experiments.figures import draw_probabilities

    steps = np.arange(0, 1000, 10)
    # lines ending where a legend inside the axes would stand (lower and upper right)
    ends = np.linspace(0.05, 0.95, 4)
    curves = [(steps, np.stack([np.linspace(0.5, e, len(steps)) + 0.01 * k for e in ends], axis=1))
              for k in range(3)]
    fig = draw_probabilities(curves, "t")
    fig.canvas.draw()
    ax = fig.axes[0]
    box = ax.get_legend().get_window_extent()
    for line in ax.get_lines():
        x, y = line.get_xdata()[-1], line.get_ydata()[-1]
        px, py = ax.transData.transform((x, y))
        assert not box.contains(px, py), f"the legend covers the end of {line.get_label()}"
    plt.close(fig)
