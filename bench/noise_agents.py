"""Agents in a noisy grid world: episodic success and steps / optimal, non-episodic finds per 1000 moves, per range noise.

Each model folder (model.zip + train.json) is flown greedily on the grid at each range-noise level (metres, 1 sigma,
no move failures): the episodic task on learner.experiments.evaluate's episodes (seeds 1 000 000 + i, 150-step
limit; the same starts and mailboxes at every level, so "moves vs exact" is the mean steps at the level over those
at 0 m), the non-episodic one for 1000 steps on mailbox seeds 0-19. A model trained with noise (train.json
"noise") has its belief weigh readings with the true noise; one trained without reads them as its training did
(the count filter; as the flight backend gives it), at level 0 the exact world itself.

    .venv/bin/python bench/noise_agents.py mission_files/models/episodic-belief runs/noise/.../seed0 --levels 0,0.5,1
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def measure(folder: Path, levels: list[float], episodes: int, seeds: int, belief: str = "auto") -> list[dict]:
    """One row per level: the model's grid figures in a world with that range noise (`belief`: auto = the readings
    weighed with the true noise where the model was trained with noise; weigh = always; count = never, the exact
    sensor's filter, as the flight backend reads it today)."""
    from stable_baselines3 import DQN

    from flightsim.grid import Noise
    from learner.experiments.evaluate import evaluate
    from learner.experiments.finds import finds_per_1000

    meta = json.loads((folder / "train.json").read_text())
    task, mode = meta["task"], meta["obs_mode"]
    trained_noisy = {"auto": "noise" in meta, "weigh": True, "count": False}[belief]
    model = DQN.load(folder / "model.zip", device="cpu")
    rows, base = [], None
    for level in levels:
        noise = Noise((level, level)) if (level > 0 or trained_noisy) else None
        row = {"model": str(folder), "task": task, "obs": mode, "trained_noise": meta.get("noise"),
               "belief_weighs_noise": trained_noisy, "range_noise": level}
        if task == "episodic":
            if noise is None:
                ev = evaluate(model, task, mode, episodes=episodes)
            else:
                from learner.experiments.evaluate import evaluate_noisy

                ev = evaluate_noisy(model, task, mode, noise, episodes, known_noise=trained_noisy)
            base = ev.mean_steps if base is None else base
            row |= {"success": ev.success_rate, "ratio": ev.mean_ratio, "mean_steps": ev.mean_steps,
                    "moves_vs_first_level": ev.mean_steps / base, "episodes": episodes}
        else:
            if noise is None:
                f = finds_per_1000(model, mode, range(seeds))
            else:
                from learner.experiments.finds import finds_noisy

                f = finds_noisy(model, mode, list(range(seeds)), 1000, noise, known_noise=trained_noisy)
            row |= {"finds_mean": float(np.mean(f)), "finds_min": int(min(f)), "finds_max": int(max(f)), "seeds": seeds}
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    """The rows as Markdown: one line per model and belief filter, one column per level."""
    levels = sorted({r["range_noise"] for r in rows})
    keyed: dict[tuple, dict] = {}
    for r in rows:
        weighs = r.get("belief_weighs_noise", r.get("trained_noise") is not None) if r["obs"] == "belief" else None
        keyed.setdefault((r["model"], weighs), {})[r["range_noise"]] = r
    out = ["| model | belief | " + " | ".join(f"{lv:g} m" for lv in levels) + " |", "|---|---|" + "---|" * len(levels)]
    for (model, weighs), by in keyed.items():
        cells = []
        for lv in levels:
            r = by.get(lv)
            if r is None:
                cells.append("-")
            elif r["task"] == "episodic":
                cells.append(f"{r['success']:.1%}, {r['ratio']:.3f}x, moves {r['moves_vs_first_level']:.2f}x")
            else:
                cells.append(f"{r['finds_mean']:.2f} (min {r['finds_min']})")
        kind = "-" if weighs is None else ("weighed" if weighs else "count")
        out.append(f"| {model} | {kind} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Measure every model folder at every level; print one JSON line per (model, level), optionally save them."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", type=Path,
                    help="model folders (model.zip and train.json); with --table, JSON files this bench wrote")
    ap.add_argument("--table", action="store_true", help="print the rows of earlier --json files as a Markdown table")
    ap.add_argument("--levels", default="0,0.5,1", help="range-noise levels, metres (default 0,0.5,1)")
    ap.add_argument("--episodes", type=int, default=300, help="episodic evaluation episodes (default 300)")
    ap.add_argument("--seeds", type=int, default=20, help="non-episodic mailbox seeds 0..N-1 (default 20)")
    ap.add_argument("--belief", choices=("auto", "weigh", "count"), default="auto",
                    help="auto: a belief weighs readings with the true noise where the model was trained with noise "
                         "(default); weigh: always; count: never (the exact sensor's filter, as flight reads it)")
    ap.add_argument("--json", type=Path, default=None, help="write all rows to this file")
    args = ap.parse_args(argv)
    if args.table:
        print(table([r for f in args.models for r in json.loads(f.read_text())]))
        return 0
    levels = [float(v) for v in args.levels.split(",")]
    rows = [r for m in args.models for r in measure(m, levels, args.episodes, args.seeds, args.belief)]
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
