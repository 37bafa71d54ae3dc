"""Fence campaign, the fence under attack: 10 000 random and adversarial GUIDED targets in wind and gusts.

Each run is one `xdrone vehicle --speedup max` in its own wind (speeds evenly 2-8 m/s, gusts 1-3 m/s,
the last run 8 m/s with 3 m/s gusts, the direction drawn from the run's seed) taking `--per-run` targets
over UDP from pymavlink (tests/faults_attack.py: every frame, NaN/infinite/huge fields, ignore-masks, just outside each edge,
above the ceiling, in the ground, bursts alternating in and out). Measured on the simulation's TRUE
position (SIM_STATE): the largest excursion outside the fence (must stay below FENCE_MARGIN 1 m), the
largest excursion of any setpoint the vehicle reported (below the 0.25 m target tolerance), the lowest
altitude; afterwards the vehicle must still be armed in GUIDED and fly a valid target.

    .venv/bin/python bench/faults_fence.py                       # 10 runs x 1000 targets (~6 min)
    .venv/bin/python bench/faults_fence.py --runs 1 --per-run 200   # a quick look

Writes runs/faults-fence.json and docs/figures/faults-fence.png; prints the table of docs/faults/fence.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from faults_support import MODES  # noqa: E402
from test_vehicle_fence_attack import attacked_vehicle  # noqa: E402

FENCE_MARGIN_M = 1.0
TARGET_TOLERANCE_M = 0.25


def wind_of(seed: int, runs: int) -> tuple[float, float, float]:
    """Run `seed`'s wind: speeds evenly from 2 to 8 m/s, gusts cycled through 1-3 m/s, the last run 8 and 3,
    the direction drawn from the seed."""
    frac = seed / max(runs - 1, 1)
    speed = 2.0 + 6.0 * frac
    gust = 3.0 if seed == runs - 1 else 1.0 + 2.0 * ((seed * 3) % runs) / max(runs - 1, 1)
    return speed, float(np.random.default_rng(1000 + seed).uniform(0, 360)), gust


def one_run(seed: int, per_run: int, runs: int) -> dict:
    """One vehicle in the seed's wind under `per_run` targets, then the alive-and-flying check."""
    speed, from_deg, gust = wind_of(seed, runs)
    rec = {"seed": seed, "wind": round(speed, 2), "dir": round(from_deg, 1), "gust": round(gust, 2), "alive": False}
    t0 = time.monotonic()
    at = None
    try:
        # the attack is on the fence, not the takeoff limit: 8 m/s with 3 m/s gusts (the last run) is over the
        # default TKOFF_WIND_MAX of 10 m/s about one instant in four (tests/test_vehicle_weather.py does the same)
        at, res = attacked_vehicle(per_run, seed, speed, from_deg, gust, params={"TKOFF_WIND_MAX": 15})
        rec.update(res)
        hb = at.wait_message("HEARTBEAT")
        rec["mode_after"] = hb.custom_mode
        at.goto(20.0, 20.0, -5.0, tolerance=0.3)
        at.delay_sim(2.0)
        rec["final_error_m"] = math.dist(at.truth, (20.0, 20.0, -5.0))
        rec["alive"] = bool(hb.custom_mode == MODES["GUIDED"] and at.armed and rec["final_error_m"] < 0.5)
        rec["sim_s"] = at.sim_ms / 1000.0
    except Exception as exc:  # a run that breaks is a finding, reported, not a crash of the bench
        rec["error"] = f"{type(exc).__name__}: {exc}"[:300]
        if at is not None:
            rec["true_excursion_m"] = at.max_excursion
    finally:
        if at is not None:
            at.close()
    rec["wall_s"] = round(time.monotonic() - t0, 1)
    return rec


def table(runs: list[dict]) -> str:
    """The markdown table of docs/faults/fence.md."""
    lines = ["| run | wind (m/s) | from (deg) | gust (m/s) | targets | refused (texts) | true excursion (m) "
             "| setpoint excursion (m) | lowest altitude (m) | alive and flying after |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| {r['seed']} | {r['wind']:.1f} | {r['dir']:.0f} | {r['gust']:.1f} | {r.get('targets', 0)} | "
                     f"{r.get('refusals', '-')} | {r.get('true_excursion_m', math.nan):.3f} | "
                     f"{r.get('setpoint_excursion_m', math.nan):.3f} | {r.get('lowest_alt_m', math.nan):.2f} | "
                     f"{'yes' if r['alive'] else 'NO: ' + r.get('error', '')} |")
    return "\n".join(lines)


def figure(runs: list[dict], path: Path) -> None:
    """Per run: the true excursion and the setpoint excursion against FENCE_MARGIN and the target tolerance."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    x = np.arange(len(runs))
    ax.bar(x - 0.2, [r.get("true_excursion_m", np.nan) for r in runs], 0.4, label="true position (SIM_STATE)")
    ax.bar(x + 0.2, [r.get("setpoint_excursion_m", np.nan) for r in runs], 0.4, label="reported setpoint")
    ax.axhline(FENCE_MARGIN_M, color="r", ls="--", lw=1, label="FENCE_MARGIN 1 m")
    ax.axhline(TARGET_TOLERANCE_M, color="k", ls=":", lw=1, label="target tolerance 0.25 m")
    ax.set_xticks(x, [f"{r['wind']:.0f} m/s\n+{r['gust']:.1f}" for r in runs], fontsize=7)
    ax.set(ylabel="largest excursion outside the fence (m)",
           title=f"{sum(r.get('targets', 0) for r in runs)} adversarial GUIDED targets, {len(runs)} runs in wind")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--per-run", type=int, default=1000)
    ap.add_argument("--json", default=str(ROOT / "runs/faults-fence.json"))
    ap.add_argument("--out", default=str(ROOT / "docs/figures/faults-fence.png"))
    args = ap.parse_args(argv)
    runs = []
    for seed in range(args.runs):
        rec = one_run(seed, args.per_run, args.runs)
        print(f"run {seed}: wind {rec['wind']:.1f} m/s from {rec['dir']:.0f} gust {rec['gust']:.1f}: "
              f"true excursion {rec.get('true_excursion_m', math.nan):.3f} m, setpoint "
              f"{rec.get('setpoint_excursion_m', math.nan):.3f} m, lowest {rec.get('lowest_alt_m', math.nan):.2f} m, "
              f"alive {rec['alive']} ({rec['wall_s']} s)", flush=True)
        runs.append(rec)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(runs, indent=1))
    figure(runs, Path(args.out))
    print(table(runs))
    total = sum(r.get("targets", 0) for r in runs)
    bad = [r for r in runs if not r["alive"] or r.get("true_excursion_m", math.inf) >= FENCE_MARGIN_M
           or r.get("setpoint_excursion_m", math.inf) > TARGET_TOLERANCE_M + 1e-3]
    print(f"\n{total} targets, {len(runs) - len(bad)}/{len(runs)} runs inside FENCE_MARGIN and alive after; "
          f"worst true excursion {max(r.get('true_excursion_m', math.nan) for r in runs):.3f} m")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
