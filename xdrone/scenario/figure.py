"""The mission figure: the flown path with the chosen moves, and the shown estimate per move over the steps."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from introspection.replay import replay_log  # noqa: E402
from protocol.actions import ACTIONS, COLOURS, MOVES  # noqa: E402


MARGIN_STEPS = 3.0
"""Expected steps saved over the next best move at which an arrow is fully opaque."""


def arrow_opacity(explanations: list) -> tuple[np.ndarray, str]:
    """Each move's arrow opacity (0.2..1) and what it shows. With expected steps (the default estimate, whose
    success is often 100 % for every move): how many steps sooner the chosen move was expected to find than the
    best other move, so a faint arrow is a move another one matched. Without: the move's success probability."""
    steps = np.array([e.steps for e in explanations], dtype=float)
    chosen = np.array([e.decision.action for e in explanations])
    rows = np.arange(len(explanations))
    if np.isfinite(steps).all():
        others = steps.copy()
        others[rows, chosen] = np.inf
        margin = others.min(axis=1) - steps[rows, chosen]
        return (0.2 + 0.8 * np.clip(margin / MARGIN_STEPS, 0, 1),
                f"arrow opacity: expected steps saved over the next best move, full at {MARGIN_STEPS:g}")
    p = np.array([e.probabilities[e.decision.action] for e in explanations], dtype=float)
    return 0.2 + 0.8 * np.clip(np.nan_to_num(p), 0, 1), "arrow opacity: success probability of the move"


def estimate_panel(explanations: list) -> tuple[str, str, np.ndarray]:
    """What the right panel plots, per step and move: (title, y label, values). The shown estimate's expected
    steps to the find where it gives them (its success probability is then often 100 % for every move, a flat
    line), else its success probabilities in percent."""
    method = ", ".join(sorted({e.method for e in explanations}))
    steps = np.array([e.steps for e in explanations], dtype=float)
    probs = np.array([e.probabilities for e in explanations], dtype=float) * 100
    lo = float(np.nanmin(probs[np.arange(len(explanations)), [e.decision.action for e in explanations]]))
    if np.isfinite(steps).any():
        return (f"expected steps to the find per move\n({method} estimate, as shown live; "
                f"the chosen move's success >= {lo:.0f} %)", "expected steps to the find", steps)
    return f"success probability per move\n({method} estimate, as shown live)", "success probability (%)", probs


def mission_figure(tlog: Path, size: float, path: Path, title: str,
                   mailboxes: list[tuple[float, float]] | None = None, flown: list[dict] | None = None) -> Path | None:
    """Left: the path seen from above (north up), each move an arrow coloured by action, its opacity how clearly
    the estimate preferred it (arrow_opacity); finds starred. Right: the shown estimate per move over the
    steps (numbered from 0, as the station numbers them: docs/steps.md)."""
    explanations = replay_log(tlog).explanations
    if not explanations:
        return None
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5.4), dpi=110, gridspec_kw={"width_ratios": [1, 1.3]})
    ax.add_patch(plt.Rectangle((0, 0), size, size, fill=False, lw=1.5, ec="black"))
    east = np.array([e.decision.east for e in explanations])
    north = np.array([e.decision.north for e in explanations])
    ax.plot(east, north, color="0.75", lw=1, zorder=1)
    alphas, opacity_text = arrow_opacity(explanations)
    for e, alpha in zip(explanations, alphas):
        d = e.decision
        dn, de = MOVES[d.action]
        ax.arrow(d.east, d.north, 0.8 * de, 0.8 * dn, width=0.08, head_width=0.35, length_includes_head=True,
                 color=COLOURS[ACTIONS[d.action]], alpha=float(alpha), zorder=2)
    ax.plot(east[0], north[0], "o", color="black", ms=7, label="start", zorder=3)
    # Where each move ended and which found a mailbox: from the pilot's flight log when given.
    if flown:
        ax.plot([east[0]] + [r["east"] for r in flown], [north[0]] + [r["north"] for r in flown], color="0.75", lw=1, zorder=1)
        found_at = [(r["east"], r["north"]) for r in flown if r["found"]]
        finds = [k for k, r in enumerate(flown) if r["found"]]
    else:
        finds = [i - 1 for i in range(1, len(explanations))
                 if explanations[i].decision.found > explanations[i - 1].decision.found]
        found_at = [(east[i + 1], north[i + 1]) for i in finds]
    for k, (fe, fn) in enumerate(found_at):
        ax.plot(fe, fn, "*", color="gold", mec="black", ms=16, zorder=4, label="mailbox found" if k == 0 else None)
    for k, (mn, me) in enumerate(mailboxes or []):
        ax.plot(me, mn, "s", mfc="none", mec="saddlebrown", ms=10, mew=2, zorder=3,
                label="mailbox (scenario)" if k == 0 else None)
    for a in ACTIONS:
        ax.plot([], [], color=COLOURS[a], lw=4, label=a)
    ax.set_xlim(-1, size + 1)
    ax.set_ylim(-1, size + 1)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=4, fontsize=8)
    ax.set_title(f"path\n({opacity_text})", fontsize=9)
    steps = [e.decision.step for e in explanations]
    right_title, ylabel, values = estimate_panel(explanations)
    for i, a in enumerate(ACTIONS):
        bx.plot(steps, values[:, i], color=COLOURS[a], label=a, lw=1.2)
    chosen = [e.decision.action for e in explanations]
    bx.scatter(steps, [values[k, c] for k, c in enumerate(chosen)], s=10, c=[COLOURS[ACTIONS[c]] for c in chosen],
               zorder=3, label="chosen")
    for i in finds:
        if i < len(steps):
            bx.axvline(steps[i], color="gold", lw=2, alpha=0.7, label="find" if i == finds[0] else None)
    if ylabel.startswith("success"):
        bx.set_ylim(0, 103)
    else:
        bx.set_ylim(bottom=0)
    bx.set_xlabel("step (numbered from 0, as in station.log)")
    bx.set_ylabel(ylabel)
    bx.set_title(right_title, fontsize=9)
    bx.grid(alpha=0.3)
    bx.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=6, fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
