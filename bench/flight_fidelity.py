"""Flight fidelity of a shipped agent: `xdrone fidelity --flight` in the settings the README reports.

Each setting flies N missions per seed through the whole stack (vehicle, pilot, station over MAVLink) with
random layouts and starts, and prints one table row per seed and, over several seeds, one for all their
flights together: success (base rate, Brier, skill, ECE), expected steps (predicted, flown, MAE over the
mean, 80 % interval coverage), claims and flags. A flight's decisions are not independent (one belief,
one path), so a few flights per seed spread widely: the per-seed rows show how far.

    .venv/bin/python bench/flight_fidelity.py --flights 4 --seeds 1,2,3
    .venv/bin/python bench/flight_fidelity.py --pool runs/a/range-noise-1-m runs/b/range-noise-1-m   # flown already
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


def _f(v, fmt: str) -> str:
    return "-" if v is None else fmt.format(v)


def row(name: str, doc: dict) -> str:
    """One markdown table row of a fidelity.json (or of `pooled` ones)."""
    s, st, c, fl = doc.get("success", {}), doc.get("steps", {}), doc.get("claims", {}), doc["flags"]
    return (f"| {name} | {doc['decisions']} | {_f(s.get('base_rate'), '{:.2f}')} | {_f(s.get('brier'), '{:.3f}')} | "
            f"{_f(s.get('brier_skill'), '{:.2f}')} | {_f(s.get('ece'), '{:.3f}')} | "
            f"{_f(st.get('mean_predicted'), '{:.1f}')} / {_f(st.get('mean_flown'), '{:.1f}')} | "
            f"{_f(st.get('mae_over_mean'), '{:.0%}')} | {_f(st.get('interval_coverage'), '{:.0%}')} | "
            f"{_f(c.get('share_with_claims'), '{:.0%}')} | {_f(c.get('all', {}).get('precision'), '{:.1%}')} | "
            f"{fl['flagged']} ({fl['of_those_flagged']}/{fl['another_move_2_steps_quicker']}) |")


def _weighted(docs: list[dict], part: str, key: str, weight: str) -> float | None:
    pairs = [(d[part][key], d[part][weight]) for d in docs if d.get(part, {}).get(key) is not None]
    total = sum(w for _, w in pairs)
    return sum(v * w for v, w in pairs) / total if total else None


def pooled(docs: list[dict]) -> dict:
    """The figures of several runs' flights together: sums of counts, means weighted by what each mean is over.
    ECE and Brier skill are the decision-weighted mean of the runs' own (their bins are not pooled)."""
    out: dict = {"decisions": sum(d["decisions"] for d in docs)}
    scored = [d for d in docs if "success" in d]
    if scored:
        for d in scored:
            d["success"]["scored"] = d["scored"]
        out["success"] = {k: _weighted(scored, "success", k, "scored")
                          for k in ("base_rate", "brier", "brier_skill", "ece")}
    steps = [d for d in docs if "steps" in d]
    if steps:
        st = {k: _weighted(steps, "steps", k, "decisions") for k in ("mean_predicted", "mean_flown", "mae",
                                                                    "interval_coverage")}
        st["mae_over_mean"] = st["mae"] / st["mean_flown"] if st["mean_flown"] else None
        out["steps"] = st
    claims = [d["claims"] for d in docs if "claims" in d]
    if claims:
        confirmed = sum(c["all"]["confirmed"] for c in claims)
        judged = confirmed + sum(c["all"]["contradicted"] for c in claims)
        out["claims"] = {"share_with_claims": sum(c["with_claims"] for c in claims) / sum(c["decisions"] for c in claims),
                         "all": {"precision": confirmed / judged if judged else None}}
    out["flags"] = {k: sum(d["flags"][k] for d in docs)
                    for k in ("flagged", "of_those_flagged", "another_move_2_steps_quicker")}
    return out


HEADER = ("| setting | decisions | base rate | Brier | skill | ECE | steps predicted / flown | MAE / mean | "
          "80 % interval | with claims | claim precision | flagged (of >= 2 quicker) |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|")


def table(groups: dict[str, list[tuple[str, dict]]]) -> str:
    """Per setting: a row per run, and with several runs one for all their flights."""
    rows = []
    for name, runs in groups.items():
        rows += [row(f"{name}{label}", doc) for label, doc in runs]
        if len(runs) > 1:
            rows.append(row(f"**{name}, all {len(runs)} seeds**", pooled([doc for _, doc in runs])))
    return HEADER + "\n" + "\n".join(rows)


def main() -> int:
    """Fly every setting at every seed (or read runs flown already), print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="mission_files/models/episodic-belief")
    p.add_argument("--flights", type=int, default=4, help="missions per setting and seed (default 4)")
    p.add_argument("--seeds", default="1", help="comma-separated seeds of the layouts and starts (default 1)")
    p.add_argument("--only", default=None, help="comma-separated setting names (default: all)")
    p.add_argument("--out", type=Path, default=Path("runs/bench-flight-fidelity"))
    p.add_argument("--pool", nargs="+", type=Path, default=None, metavar="DIR",
                   help="print the table of fidelity folders flown already (one setting), with their pooled row")
    args = p.parse_args()
    if args.pool:
        docs = [(f" ({d})", json.loads((d / "fidelity.json").read_text())) for d in args.pool]
        print(table({"runs": docs}))
        return 0
    names = (list(SETTINGS) if args.only is None else [args.only] if args.only in SETTINGS
             else [n.strip() for n in args.only.split(",")])  # a setting's own name may hold a comma
    seeds = [int(s) for s in args.seeds.split(",")]
    groups: dict[str, list[tuple[str, dict]]] = {}
    for name in names:
        for seed in seeds:
            out = args.out / name.replace(" ", "-").replace(",", "").replace("/", "") / f"seed-{seed}"
            t0 = time.perf_counter()
            cmd = [sys.executable, "-m", "xdrone.cli", "fidelity", "--model", args.model, "--flight",
                   str(args.flights), "--seed", str(seed), "--out", str(out), *SETTINGS[name]]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                print(f"{name}, seed {seed}: failed ({res.returncode}): {res.stderr.strip()[-500:]}", file=sys.stderr)
                continue
            groups.setdefault(name, []).append((f", seed {seed}", json.loads((out / "fidelity.json").read_text())))
            print(f"{name}, seed {seed}: {args.flights} flights in {time.perf_counter() - t0:.0f} s", file=sys.stderr,
                  flush=True)
    print(f"{args.model}, {args.flights} flights per setting and seed\n")
    print(table(groups))
    return 0


if __name__ == "__main__":
    sys.exit(main())
