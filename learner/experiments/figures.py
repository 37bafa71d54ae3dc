"""The reproduction's figures: mean success probability per action over training, +/- 1 std over agents."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from protocol.actions import ACTIONS, COLOURS, P_COLUMNS  # noqa: E402


def read_problog(path: Path, probe: str) -> tuple[np.ndarray, np.ndarray]:
    """Steps and (T, 4) probabilities of one probe from a problog.csv."""
    steps, probs = [], []
    with path.open() as f:
        for row in csv.DictReader(f):
            if row["probe"] == probe:
                steps.append(int(row["step"]))
                probs.append([float(row[c]) for c in P_COLUMNS])
    return np.array(steps), np.array(probs).reshape(-1, len(ACTIONS))


def probability_figure(problogs: list[Path], probe: str, title: str, path: Path, points: int = 200) -> Path:
    """Plot the agents' probabilities at a probe on a common step grid (linear interpolation)."""
    fig = draw_probabilities([read_problog(p, probe) for p in problogs], title, points)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def draw_probabilities(curves: list[tuple[np.ndarray, np.ndarray]], title: str, points: int = 200):
    """The figure of `probability_figure` from (steps, probabilities) per agent; its legend stands beside the
    axes, so it never covers the lines' ends, where the final values are read."""
    curves = [(s, p) for s, p in curves if len(s) >= 2]
    fig, ax = plt.subplots(figsize=(9.5, 4.2), dpi=110)
    if curves:
        lo = max(s[0] for s, _ in curves)
        hi = min(s[-1] for s, _ in curves)
        grid = np.linspace(lo, hi, points)
        for i, a in enumerate(ACTIONS):
            ys = np.stack([np.interp(grid, s, p[:, i]) for s, p in curves])
            m, sd = ys.mean(axis=0), ys.std(axis=0)
            ax.plot(grid, m * 100, color=COLOURS[a], label=f"{a} (final {m[-1] * 100:.0f} %)")
            ax.fill_between(grid, np.clip(m - sd, 0, 1) * 100, np.clip(m + sd, 0, 1) * 100, color=COLOURS[a], alpha=0.18, linewidth=0)
    ax.set_xlabel("time step")
    ax.set_ylabel("success probability (%)")
    ax.set_ylim(0, 102)
    ax.set_title(f"{title}  ({len(curves)} agents, mean ± 1 std)")
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=9)
    else:  # a run shorter than its learning start logged no probe values: say so rather than draw blank axes
        ax.text(0.5, 0.5, "no probe values logged (the run ended before learning started)", ha="center",
                va="center", transform=ax.transAxes)
    fig.tight_layout()
    return fig
