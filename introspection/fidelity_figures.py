"""Figures of the fidelity audit: a reliability diagram per estimator, estimated vs true success per action."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from introspection.metrics import ECE_BINS, ece, reliability  # noqa: E402
from protocol.actions import ACTIONS  # noqa: E402


def reliability_figure(path: Path, estimates: dict[str, np.ndarray], truth: np.ndarray, title: str) -> Path:
    """One reliability diagram per estimator: mean true success against mean estimate per bin, counts below."""
    n = len(estimates)
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows), squeeze=False)
    for ax, (name, p) in zip(axes.ravel(), estimates.items()):
        mean_p, mean_y, count = reliability(p, truth)
        ok = count > 0
        ax.plot([0, 1], [0, 1], color="grey", lw=1, ls="--")
        ax.bar((np.arange(ECE_BINS) + 0.5) / ECE_BINS, np.where(ok, mean_y, 0), width=1 / ECE_BINS, alpha=0.35,
               edgecolor="tab:blue", label="true success per bin")
        ax.plot(mean_p[ok], mean_y[ok], "o-", color="tab:blue", ms=4)
        ax.set_title(f"{name}: ECE {ece(p, truth):.3f}")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("estimated success")
        ax.set_ylabel("true success")
        share = count / count.sum()
        ax2 = ax.twinx()
        ax2.step(np.arange(ECE_BINS + 1) / ECE_BINS, np.append(share, share[-1]), where="post", color="tab:orange", lw=1)
        ax2.set_ylim(0, 1)
        ax2.set_yticks([])
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(f"Reliability ({title}); orange: share of (state, action) pairs per bin")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def by_action_figure(path: Path, estimates: dict[str, np.ndarray], truth: np.ndarray, chosen: np.ndarray,
                     title: str) -> Path:
    """Per action (chosen apart from the others): mean estimate of each method beside the mean true success."""
    rows = np.arange(len(truth))
    groups = [("chosen", np.zeros_like(truth, dtype=bool))] + [(a, np.zeros_like(truth, dtype=bool)) for a in ACTIONS]
    groups[0][1][rows, chosen] = True
    for i, a in enumerate(ACTIONS):
        groups[i + 1][1][:, i] = True
    labels = [g[0] for g in groups]
    width = 0.8 / (len(estimates) + 1)
    fig, ax = plt.subplots(figsize=(9, 4.2))
    x = np.arange(len(groups))
    ax.bar(x - 0.4 + width / 2, [truth[m].mean() for _, m in groups], width, color="black", label="true (Monte-Carlo)")
    for k, (name, p) in enumerate(estimates.items()):
        ax.bar(x - 0.4 + width * (k + 1.5), [p[m].mean() for _, m in groups], width, label=name)
    ax.set_xticks(x, labels)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("mean success")
    ax.set_title(f"Estimated vs true success per action ({title})")
    ax.legend(fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def brier_figure(path: Path, per_task: dict, title: str) -> Path:
    """Per task: each estimator's Brier score (mean over agents) against the constant base rate's."""
    tasks = list(per_task)
    methods = sorted({m for cell in per_task.values() for m in cell["methods"]})
    fig, axes = plt.subplots(1, len(tasks), figsize=(5.5 * len(tasks), 4.0), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        cell = per_task[task]
        vals = [cell["methods"].get(m, {}).get("brier") or 0.0 for m in methods]
        ax.bar(methods, vals, color=["tab:green" if m == "rollout" else "tab:grey" for m in methods])
        ax.axhline(cell["base_rate_brier"], color="tab:red", ls="--", label="constant base rate")
        ax.set_title(f"{task} ({cell['agents']} agents)")
        ax.set_ylabel("Brier score (lower is better)")
        ax.tick_params(axis="x", rotation=30)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
