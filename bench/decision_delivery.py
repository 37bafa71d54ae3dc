"""Decisions delivered over lossy links: faults-lossy at several fault seeds and loss rates, one mission each.

Each case is the suite's mission (tests/test_cli_mission_decision_delivery.py flies the 30 % one): vehicle,
station and pilot processes with a fault-injecting relay on every link. Prints per case the decisions flown,
lost, resent and recovered, moves flown twice, and the mission's wall time.

    .venv/bin/python bench/decision_delivery.py            # seeds 1-3 at 20 %, seed 1 at 30 % (about 5 minutes)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

CASES = ((1, 20), (2, 20), (3, 20), (1, 30))


def main() -> int:
    """Fly every case, print the table."""
    from test_cli_mission_decision_delivery import fly_lossy

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default=None, help="comma-separated SEED:LOSS pairs (default 1:20,2:20,3:20,1:30)")
    args = p.parse_args()
    cases = CASES if args.cases is None else [tuple(int(v) for v in c.split(":")) for c in args.cases.split(",")]
    print("| fault seed | loss | decisions flown | lost | resends | recovered | moves flown twice | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    for seed, loss in cases:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res, report, _ = fly_lossy(Path(tmp), seed, loss)
            wall = time.perf_counter() - t0
        if not report:
            print(f"| {seed} | {loss} % | failed ({res.returncode}): {res.stderr.strip()[-200:]} |")
            continue
        d, m = report["decisions"], report["moves"]
        print(f"| {seed} | {loss} % | {d['flown']} | {d['lost']} | {d['delivery']['resends']} | "
              f"{d['delivery']['recovered']} | {m['moves_executed_twice']} | {wall:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
