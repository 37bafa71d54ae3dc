"""Benchmark and table: every estimator on every shipped model against Monte-Carlo truth.

    .venv/bin/python bench/fidelity.py [--states 1000] [--out runs/bench-fidelity]

Prints, per model, the time the ground truth took (1000 states x 4 actions, per set) and the
estimators side by side; writes each model's fidelity artefacts and `table.md` (the table of docs/method.md).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from stable_baselines3 import DQN

from learner.estimates.fidelity import FidelitySettings, run_fidelity
from xdrone.commands.fidelity import format_table

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def main() -> None:
    """Run the audit on each shipped model and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sigma", type=float, default=0.0)
    ap.add_argument("--range-noise", type=float, default=0.0)
    ap.add_argument("--out", type=Path, default=Path("runs/bench-fidelity"))
    args = ap.parse_args()
    rows = ["| model | method | Brier | skill | ECE | AUROC | Spearman | ordering | steps MAE | µs / decision |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for folder in sorted(p for p in MODELS.iterdir() if (p / "model.zip").exists()):
        meta = json.loads((folder / "train.json").read_text())
        model = DQN.load(folder / "model.zip", device="cpu")
        t0 = time.perf_counter()
        doc = run_fidelity(model, folder, meta["task"], meta["obs_mode"],
                           FidelitySettings(args.states, args.seed, args.sigma, args.range_noise), args.out / folder.name)
        print(f"\n{folder.name}: truth for {2 * args.states} states x 4 actions in {doc['truth_seconds']:.1f} s "
              f"({doc['truth_seconds'] / 2:.1f} s per {args.states} states); audit {time.perf_counter() - t0:.1f} s")
        print(format_table(doc))
        rows.append(f"| {folder.name} | base rate {doc['base_rate']:.3f} | {doc['base_rate_brier']:.4f} | 0 | | | | | | |")
        for name, m in doc["methods"].items():
            if not m["available"]:
                continue
            def f(k, fmt="{:.3f}"):
                return "-" if m.get(k) is None else fmt.format(m[k])
            bold = "**" if name == doc["default"] else ""
            rows.append(f"| | {bold}{name}{bold} | {f('brier', '{:.4f}')} | {f('brier_skill', '{:.2f}')} | {f('ece')} | "
                        f"{f('auroc', '{:.2f}')} | {f('spearman', '{:.2f}')} | {f('ordering_agreement', '{:.0%}')} | "
                        f"{f('steps_mae', '{:.1f}')} | {m['seconds_per_decision'] * 1e6:.0f} |")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text("\n".join(rows) + "\n")
    print(f"\ntable: {args.out / 'table.md'}")


if __name__ == "__main__":
    main()
