"""Flight fidelity of a shipped agent: `xdrone fidelity --flight` in the settings the README reports.

Each setting flies N missions through the whole stack (vehicle, pilot, station over MAVLink) with random
layouts and starts from one seed, and prints one table row: success (base rate, Brier, skill, ECE),
expected steps (predicted, flown, MAE over the mean, 80 % interval coverage), claims and flags.

    .venv/bin/python bench/flight_fidelity.py --model mission_files/models/episodic-belief --flights 6 --seed 1
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

SETTINGS = {
    "nominal": [],
    "range noise 0.5 m": ["--range-noise", "0.5"],
    "range noise 1 m": ["--range-noise", "1.0"],
    "wind 8 m/s, gusts 3": ["--wind", "8,3"],
    "step budget 25": ["--step-budget", "25"],
}


def row(name: str, doc: dict) -> str:
    """One markdown table row of a fidelity.json."""
    def f(v, fmt):
        return "-" if v is None else fmt.format(v)

    s, st, c, fl = doc.get("success", {}), doc.get("steps", {}), doc.get("claims", {}), doc["flags"]
    return (f"| {name} | {doc['decisions']} | {f(s.get('base_rate'), '{:.2f}')} | {f(s.get('brier'), '{:.3f}')} | "
            f"{f(s.get('brier_skill'), '{:.2f}')} | {f(s.get('ece'), '{:.3f}')} | "
            f"{f(st.get('mean_predicted'), '{:.1f}')} / {f(st.get('mean_flown'), '{:.1f}')} | "
            f"{f(st.get('mae_over_mean'), '{:.0%}')} | {f(st.get('interval_coverage'), '{:.0%}')} | "
            f"{f(c.get('share_with_claims'), '{:.0%}')} | {f(c.get('all', {}).get('precision'), '{:.1%}')} | "
            f"{fl['flagged']} ({fl['of_those_flagged']}/{fl['another_move_2_steps_quicker']}) |")


HEADER = ("| setting | decisions | base rate | Brier | skill | ECE | steps predicted / flown | MAE / mean | "
          "80 % interval | with claims | claim precision | flagged (of >= 2 quicker) |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|")


def main() -> int:
    """Fly every setting, print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="mission_files/models/episodic-belief")
    p.add_argument("--flights", type=int, default=6)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--only", default=None, help="comma-separated setting names (default: all)")
    p.add_argument("--out", type=Path, default=Path("runs/bench-flight-fidelity"))
    args = p.parse_args()
    names = list(SETTINGS) if args.only is None else [n.strip() for n in args.only.split(",")]
    rows = []
    for name in names:
        out = args.out / name.replace(" ", "-").replace(",", "").replace("/", "")
        t0 = time.perf_counter()
        cmd = [sys.executable, "-m", "xdrone.cli", "fidelity", "--model", args.model, "--flight", str(args.flights),
               "--seed", str(args.seed), "--out", str(out), *SETTINGS[name]]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            print(f"{name}: failed ({res.returncode}): {res.stderr.strip()[-500:]}", file=sys.stderr)
            continue
        rows.append(row(name, json.loads((out / "fidelity.json").read_text())))
        print(f"{name}: {args.flights} flights in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    print(f"{args.model}, {args.flights} flights per setting, seed {args.seed}\n")
    print(HEADER)
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
