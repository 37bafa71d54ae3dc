"""Benchmark: what the control rate does to gusts and to takeoffs in wind (docs/vehicle-speed.md, "Gusts").

Part 1 flies the suite's gusty flight plan (tests/faults_plans.weather_flight: takeoff, 4 moves of 1 m at the
square's centre, the downwind fence line, landing) through a real `xdrone vehicle --control-rate R --wind-seed N
--wind-speed 8 --wind-dir 45 --wind-gust 3 --speedup max`, one flight per wind seed and rate. Each move is
measured in lockstep on the simulation's true position (tests/faults_support.Autotest.move), so every rate that
is a multiple of the gusts' 20 Hz meets the same wind. Per rate it prints the centre moves not settled within
0.1, 0.15 and 0.2 m in 4 s, their median settle times, the flights whose median move did not settle (what
the suite's wind test fails on; it uses 0.15 m), and the hold error after 2 s.

Part 2 takes off in-process into 8 and 10 m/s wind with 3 m/s gusts (bench/faults_weather.takeoff_limit,
8 directions x `--takeoff-seeds` wind seeds, the same gusts at every rate) and prints the worst, p90 and median
lean of the first 10 s.

    .venv/bin/python bench/control_rate.py                        # 20 and 60 Hz, 24 wind seeds (~4 min)
    .venv/bin/python bench/control_rate.py --rates 10,20 --seeds 8

Prints figures; not a pass/fail test. Writes runs/control-rate.json.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

from faults_plans import weather_flight  # noqa: E402
from faults_support import Autotest  # noqa: E402
from faults_weather import takeoff_limit  # noqa: E402

CENTRE_MOVES = 4
TOLERANCES_M = (0.1, 0.15, 0.2)
WINDOW_S = 4.0


def settle_s(trace: list[tuple[float, float]], tolerance: float) -> float:
    """The last time the error exceeded `tolerance`, or WINDOW_S when the move ended outside it."""
    if not trace or trace[-1][1] > tolerance:
        return WINDOW_S
    return max((t for t, err in trace if err > tolerance), default=0.0)


def gusty_flights(rate: float, seeds: range) -> list[list[list[tuple[float, float]]]]:
    """Per wind seed, the error traces of the flight's centre moves."""
    flights = []
    for seed in seeds:
        at = Autotest("--wind-speed", "8", "--wind-dir", "45", "--wind-gust", "3", "--wind-seed", str(seed),
                      "--control-rate", f"{rate:g}", "--stream-cap", "5000")
        try:
            at.set_param("SR_BUDGET_BPS", 0)
            at.set_param("TKOFF_WIND_MAX", 15)  # 8 m/s with 3 m/s gusts crosses 10 m/s at times: not this test's point
            weather_flight(at, 45.0, moves=CENTRE_MOVES, edge_moves=2)
        finally:
            at.close()
        flights.append(at.traces[:CENTRE_MOVES])
        worst = max((err for tr in flights[-1] for _, err in tr), default=0.0)
        print(f"  {rate:g} Hz, wind seed {seed}: settle (0.1 m) {[round(settle_s(tr, 0.1), 2) for tr in flights[-1]]}, "
              f"largest error {worst:.2f} m" + (f"; the vehicle said: {at.texts}" if worst > 1.5 else ""), flush=True)
    return flights


def gust_summary(flights: list[list[list[tuple[float, float]]]]) -> dict:
    """The table row of one rate."""
    moves = [tr for f in flights for tr in f]
    row = {"moves": len(moves), "flights": len(flights)}
    for tol in TOLERANCES_M:
        s = [settle_s(tr, tol) for tr in moves]
        row[f"unsettled_{tol:g}"] = sum(x >= WINDOW_S for x in s)
        row[f"median_{tol:g}"] = statistics.median(s)
        row[f"flights_mostly_unsettled_{tol:g}"] = sum(
            statistics.median([settle_s(tr, tol) for tr in f]) >= WINDOW_S for f in flights)
    late = sorted(err for tr in moves for t, err in tr if t > 2.0)
    row["hold_rms"] = math.sqrt(sum(e * e for e in late) / len(late))
    row["hold_p95"] = late[int(0.95 * (len(late) - 1))]
    row["hold_max"] = late[-1]
    return row


def takeoff_summary(rate: float, seeds: int) -> dict:
    """Worst, p90 and median lean per wind speed, and how many takeoffs held their place."""
    rows = takeoff_limit([8.0, 10.0], 8, 3.0, seeds, control_rate_hz=rate, quiet=True)
    out = {}
    for speed in (8.0, 10.0):
        lean = sorted(r["lean_deg"] for r in rows if r["speed"] == speed)
        out[f"{speed:g}"] = {"n": len(lean), "max": lean[-1], "p90": lean[int(0.9 * (len(lean) - 1))],
                             "median": statistics.median(lean),
                             "held": sum(r["ok"] for r in rows if r["speed"] == speed)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", default="20,60", help="control rates, Hz (xdrone vehicle --control-rate)")
    ap.add_argument("--seeds", type=int, default=24, help="wind seeds 1..N of the gusty flights")
    ap.add_argument("--takeoff-seeds", type=int, default=8, help="wind seeds of the takeoffs (x 8 directions)")
    ap.add_argument("--json", default=str(ROOT / "runs/control-rate.json"))
    args = ap.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",") if r.strip()]
    results = {}
    for rate in rates:
        results[f"{rate:g}"] = {"gusts": gust_summary(gusty_flights(rate, range(1, args.seeds + 1))),
                                "takeoffs": takeoff_summary(rate, args.takeoff_seeds)}
    print(f"\n8 m/s from 045 with 3 m/s gusts, {args.seeds} wind seeds x {CENTRE_MOVES} moves at the centre:")
    print("(per tolerance: moves not settled within it in 4 s, their median settle time, and the flights whose median "
          "move did not settle: what the suite's test fails on)")
    print("| control | " + " | ".join(f"{t:g} m: moves never / median / flights failed" for t in TOLERANCES_M)
          + " | hold error after 2 s: RMS / p95 / max |")
    print("|---|" + "---|" * (len(TOLERANCES_M) + 1))
    for rate, r in results.items():
        g = r["gusts"]
        cells = [f"{g[f'unsettled_{t:g}']} of {g['moves']} / {g[f'median_{t:g}']:.2f} s / "
                 f"{g[f'flights_mostly_unsettled_{t:g}']} of {g['flights']}" for t in TOLERANCES_M]
        print(f"| {rate} Hz | " + " | ".join(cells)
              + f" | {g['hold_rms']:.3f} / {g['hold_p95']:.3f} / {g['hold_max']:.3f} m |")
    print(f"\ntakeoffs into wind with 3 m/s gusts, 8 directions x {args.takeoff_seeds} wind seeds (lean, degrees):")
    for rate, r in results.items():
        for speed, t in r["takeoffs"].items():
            print(f"  {rate} Hz, {speed} m/s: worst {t['max']:.1f}, p90 {t['p90']:.1f}, median {t['median']:.1f}; "
                  f"{t['held']} of {t['n']} held their place")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
