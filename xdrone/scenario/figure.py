"""The mission figure: the flown path with the chosen moves and their success probabilities."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from introspection.replay import replay_log  # noqa: E402
from protocol.actions import ACTIONS, COLOURS, MOVES  # noqa: E402


def mission_figure(tlog: Path, size: float, path: Path, title: str,
                   mailboxes: list[tuple[float, float]] | None = None, flown: list[dict] | None = None) -> Path | None:
    """Left: the path seen from above (north up), each move an arrow coloured by action, its
    opacity the chosen move's probability; finds starred. Right: P per action over the steps."""
    explanations = replay_log(tlog).explanations
    if not explanations:
        return None
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5.4), dpi=110, gridspec_kw={"width_ratios": [1, 1.3]})
    ax.add_patch(plt.Rectangle((0, 0), size, size, fill=False, lw=1.5, ec="black"))
    east = np.array([e.decision.east for e in explanations])
    north = np.array([e.decision.north for e in explanations])
    ax.plot(east, north, color="0.75", lw=1, zorder=1)
    for e in explanations:
        d = e.decision
        dn, de = MOVES[d.action]
        p = e.probabilities[d.action]
        ax.arrow(d.east, d.north, 0.8 * de, 0.8 * dn, width=0.08, head_width=0.35, length_includes_head=True,
                 color=COLOURS[ACTIONS[d.action]], alpha=0.25 + 0.75 * p, zorder=2)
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
    ax.set_title("path (arrow opacity = success probability of the move)")
    steps = [e.decision.step for e in explanations]
    probs = np.array([e.probabilities for e in explanations])
    for i, a in enumerate(ACTIONS):
        bx.plot(steps, probs[:, i] * 100, color=COLOURS[a], label=a, lw=1.2)
    chosen = [e.decision.action for e in explanations]
    bx.scatter(steps, [probs[k, c] * 100 for k, c in enumerate(chosen)], s=10, c=[COLOURS[ACTIONS[c]] for c in chosen],
               zorder=3, label="chosen")
    for i in finds:
        if i < len(steps):
            bx.axvline(steps[i], color="gold", lw=2, alpha=0.7, label="find" if i == finds[0] else None)
    bx.set_ylim(0, 103)
    bx.set_xlabel("step")
    bx.set_ylabel("success probability (%)")
    bx.set_title("success probabilities (history normalisation, as live)")
    bx.grid(alpha=0.3)
    bx.legend(loc="lower right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
