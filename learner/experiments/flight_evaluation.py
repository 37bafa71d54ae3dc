"""An agent judged by its flights: success, moves against the shortest path, finds per 1000 moves, time and energy.

`xdrone evaluate --flight N` flies N missions through the whole stack (the runner of `xdrone fidelity --flight`)
and hands each flight's log here. Per flight: the moves flown, the finds, the seconds and milliamp-hours the moves
took (the flight log's mean per move times the moves: the take-off and landing are not the search's). Over the
flights: episodic success (a find before the 150-step limit) and the mean of moves / shortest path (Manhattan, start
cell to the cell of the mailbox the search began with) over the successes; finds per 1000 moves over all flights; seconds and mAh per find.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flightsim.world import WorldConfig
from introspection.explainer import Explanation
from learner.estimates.flight_audit import mailboxes_at

__all__ = ["flight_record", "summarise", "format_table", "figure"]


def flight_record(index: int, task: str, start: tuple[int, int], mailboxes: list[tuple[float, float]], log: dict,
                  config: WorldConfig | None = None, explanations: Sequence[Explanation] = ()) -> dict[str, Any]:
    """One flight's figures from its flight log (`learner.flight.pilot.FlightLog` as JSON) and its decisions.

    The search's mailbox is the one its first decision's range reading came from (`mailboxes_at`, as the flight
    audit scores it): the vehicle may find the list's first mailbox on the way to the start cell. Without
    decisions (a flight that made none), the list's first."""
    cfg = config or WorldConfig()
    moves = len(log.get("steps", []))
    finds = int(log.get("finds", 0))
    first = tuple(float(v) for v in mailboxes_at(list(explanations), mailboxes)[0]) if explanations else mailboxes[0]
    box = [int(math.floor(v / cfg.cell)) for v in first]
    shortest = abs(start[0] - box[0]) + abs(start[1] - box[1])
    spm, mah = log.get("seconds_per_move"), log.get("mah_per_move")
    return {"flight": index, "task": task, "start": list(start), "mailbox": list(first), "moves": moves,
            "finds": finds, "shortest": shortest,
            "seconds": None if spm is None else float(spm) * moves, "mah": None if mah is None else float(mah) * moves,
            "ended_by": log.get("ended_by", ""), "error": log.get("error", "")}


def _per_find(values: list, finds: int) -> float | None:
    known = [v for v in values if v is not None]
    return float(sum(known)) / finds if finds and known else None


def summarise(task: str, records: list[dict]) -> dict[str, Any]:
    """The figures over the flights (see the module docstring); None where there is nothing to measure."""
    moves = sum(r["moves"] for r in records)
    finds = sum(r["finds"] for r in records)
    out: dict[str, Any] = {"task": task, "flights": len(records), "moves": moves, "finds": finds,
                           "finds_per_1000_moves": 1000.0 * finds / moves if moves else None,
                           "seconds_per_find": _per_find([r["seconds"] for r in records], finds),
                           "mah_per_find": _per_find([r["mah"] for r in records], finds),
                           "errors": sum(bool(r["error"]) for r in records)}
    if task == "episodic":
        ok = [r for r in records if r["finds"] >= 1]
        out["success"] = len(ok) / len(records) if records else None
        out["moves_over_shortest"] = (float(np.mean([r["moves"] / max(r["shortest"], 1) for r in ok]))
                                      if ok else None)
        out["mean_moves"] = float(np.mean([r["moves"] for r in ok])) if ok else None
    return out


def format_table(result: dict) -> str:
    """The figures as a small Markdown table (one row: this model in this world)."""
    def f(v, fmt: str) -> str:
        return "-" if v is None else fmt.format(v)

    s = result["summary"]
    head = ["model", "task", "range noise (m)", "wind (m/s)", "flights", "success", "moves / shortest",
            "finds per 1000 moves", "s per find", "mAh per find"]
    row = [result["model"], s["task"], f"{result['range_noise']:g}", "{:g},{:g}".format(*result["wind"]),
           str(s["flights"]), f(s.get("success"), "{:.0%}"), f(s.get("moves_over_shortest"), "{:.2f}"),
           f(s["finds_per_1000_moves"], "{:.1f}"), f(s["seconds_per_find"], "{:.0f}"), f(s["mah_per_find"], "{:.0f}")]
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head), "| " + " | ".join(row) + " |"])


def figure(path: Path, result: dict) -> None:
    """Per flight: moves and the shortest path (episodic) or finds per 1000 moves (non-episodic), and time per move."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = result["records"]
    idx = np.arange(len(recs))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    if result["summary"]["task"] == "episodic":
        axes[0].bar(idx - 0.2, [r["moves"] for r in recs], 0.4, label="moves flown")
        axes[0].bar(idx + 0.2, [r["shortest"] for r in recs], 0.4, label="shortest path")
        axes[0].set_ylabel("moves")
    else:
        axes[0].bar(idx, [1000.0 * r["finds"] / max(r["moves"], 1) for r in recs], 0.6, label="finds per 1000 moves")
        axes[0].set_ylabel("finds per 1000 moves")
    axes[0].set_xlabel("flight")
    axes[0].legend()
    per_move = [(r["seconds"] / r["moves"]) if r["seconds"] and r["moves"] else 0.0 for r in recs]
    axes[1].bar(idx, per_move, 0.6, color="tab:gray")
    axes[1].set_xlabel("flight")
    axes[1].set_ylabel("seconds per move")
    for ax in axes:
        ax.set_xticks(idx)  # one tick per flight, numbered as the records are
    fig.suptitle(f"{result['model']}: range noise {result['range_noise']:g} m, wind "
                 + "{:g} m/s (gust {:g})".format(*result["wind"]))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
