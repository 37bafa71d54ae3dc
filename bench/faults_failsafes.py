"""Failsafe campaign: how long the pack lasts, and what GPS dropouts of each length do.

Part 1 (endurance): a vehicle hovers at 5 m on a full pack (default BATT_* parameters) until the
battery failsafe's RTL lands it; records the voltage under load, the current, and when "Battery 1 is
low" and "critical" came. Part 2 (dropouts): in wind and gusts, SIM_GPS_DISABLE for 1-12 s while
holding a point, several seeds each; records whether the flight went on or the EKF failsafe landed,
when the failsafe came, the estimate's error against the truth (dead reckoning) and how far the
vehicle drifted from its point. In-process (autopilot.vehicle.Vehicle), truth read directly.

    .venv/bin/python bench/faults_failsafes.py                     # ~3 min
    .venv/bin/python bench/faults_failsafes.py --seeds 1 --outages 2,10

Writes docs/figures/faults-failsafes.png and runs/faults-failsafes.json; prints the tables of
docs/faults/failsafes.md.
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

from autopilot.modes import GUIDED  # noqa: E402
from autopilot.vehicle import Vehicle, VehicleConfig  # noqa: E402
from flightsim.wind import WindConfig  # noqa: E402


def airborne(config: VehicleConfig) -> Vehicle:
    """Booted, armed, at 5 m over the square's centre."""
    v = Vehicle(config)
    v.run_for(2.5)
    assert v.set_mode(GUIDED).ok and v.arm().ok and v.takeoff(5.0).ok
    v.run_for(8.0)
    return v


def endurance(sample_s: float = 5.0) -> dict:
    """Hover on a full pack until the failsafe has landed the vehicle."""
    v = airborne(VehicleConfig(start_ne=(20.0, 20.0)))
    b = v.battery
    trace, events = [], {}
    while v.armed and v.time_s < 3600.0:
        v.run_for(sample_s)
        trace.append((v.time_s, b.voltage_v, b.current_a, b.consumed_mah))
        for t, _, text in v.statustext_log:
            for key in ("low", "critical"):
                if text.startswith(f"Battery 1 is {key}") and key not in events:
                    events[key] = {"t_s": t, "text": text}
    events["landed_s"] = v.time_s
    return {"trace": trace, "events": events, "mean_current_a": statistics.mean(c for _, _, c, _ in trace)}


def dropout(outage_s: float, seed: int, wind: float, gust: float) -> dict:
    """Hold a point, lose the GPS for outage_s, get it back; what happened."""
    cfg = VehicleConfig(start_ne=(20.0, 20.0), mailbox_seed=seed,
                        wind=WindConfig(speed_mps=wind, from_deg=45.0 * seed, gust_sigma_mps=gust, seed=seed))
    cfg.sensors.seed = seed
    v = airborne(cfg)
    point = (20.0, 20.0)
    v.params.set("SIM_GPS_DISABLE", 1)
    t0 = v.time_s
    est_err = drift = 0.0
    failsafe_s = None
    while v.time_s - t0 < outage_s:
        v.run_for(0.1)
        n, e, _ = v.true_position_ned()
        en, ee, _ = v.position_ned
        est_err = max(est_err, math.hypot(n - en, e - ee))
        drift = max(drift, math.hypot(n - point[0], e - point[1]))
        if failsafe_s is None and any(t > t0 and text == "EKF variance" for t, _, text in v.statustext_log[-5:]):
            failsafe_s = v.time_s - t0
    v.params.set("SIM_GPS_DISABLE", 0)
    v.run_for(30.0)
    n, e, d = v.true_position_ned()
    landed = not v.armed
    return {"outage_s": outage_s, "seed": seed, "failsafe_after_s": failsafe_s, "landed": landed,
            "mode": v.mode_name, "dead_reckoning_error_m": est_err, "drift_m": drift,
            "end_offset_m": math.hypot(n - point[0], e - point[1])}


def tables(end: dict, drops: list[dict]) -> str:
    """The markdown tables of docs/faults/failsafes.md."""
    ev = end["events"]
    lines = ["| event | simulated time (s) | text |", "|---|---|---|"]
    for key in ("low", "critical"):
        if key in ev:
            lines.append(f"| battery {key} | {ev[key]['t_s']:.0f} | {ev[key]['text']} |")
    lines.append(f"| landed and disarmed | {ev['landed_s']:.0f} | (mean current {end['mean_current_a']:.1f} A) |")
    lines += ["", "| GPS outage (s) | runs | went on | EKF failsafe landed | failsafe after (s) | dead-reckoning "
              "error max (m) | drift max (m) |", "|---|---|---|---|---|---|---|"]
    for o in sorted({d["outage_s"] for d in drops}):
        rows = [d for d in drops if d["outage_s"] == o]
        fs = [d["failsafe_after_s"] for d in rows if d["failsafe_after_s"] is not None]
        went_on, landed = sum(not d["landed"] for d in rows), sum(d["landed"] for d in rows)
        lines.append(f"| {o:g} | {len(rows)} | {went_on} | {landed} | "
                     f"{(f'{min(fs):.1f}-{max(fs):.1f}' if fs else '-')} | "
                     f"{max(d['dead_reckoning_error_m'] for d in rows):.2f} | {max(d['drift_m'] for d in rows):.2f} |")
    return "\n".join(lines)


def figure(end: dict, drops: list[dict], path: Path, low_v: float, crt_v: float) -> None:
    """Voltage under load against time on a full pack; dead-reckoning error against the outage length."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    t = [x[0] / 60.0 for x in end["trace"]]
    a.plot(t, [x[1] for x in end["trace"]], label="pack voltage under load")
    a.axhline(low_v, color="orange", ls="--", lw=1, label=f"BATT_LOW_VOLT {low_v:g} V")
    a.axhline(crt_v, color="r", ls="--", lw=1, label=f"BATT_CRT_VOLT {crt_v:g} V")
    for key, colour in (("low", "orange"), ("critical", "r")):
        if key in end["events"]:
            a.axvline(end["events"][key]["t_s"] / 60.0, color=colour, lw=0.8)
    a.set(xlabel="hover time (min)", ylabel="V", title="4S 3300 mAh pack, hover at 5 m")
    a.legend(fontsize=7)
    a.grid(alpha=0.3)
    outages = sorted({d["outage_s"] for d in drops})
    for key, label in (("dead_reckoning_error_m", "estimate error (max)"), ("drift_m", "drift from the point (max)")):
        b.plot(outages, [max(d[key] for d in drops if d["outage_s"] == o) for o in outages], "o-", label=label)
    from autopilot.estimator import DEAD_RECKON_S
    b.axvline(DEAD_RECKON_S + 1.0, color="r", ls="--", lw=1, label="EKF failsafe (dead reckoning given up + 1 s)")
    b.set(xlabel="GPS outage (s)", ylabel="m", title="GPS dropout in wind: dead reckoning")
    b.legend(fontsize=7)
    b.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--outages", default="1,2,4,6,7,8,10,12", help="GPS outage lengths, simulated seconds")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--wind", type=float, default=6.0)
    ap.add_argument("--gust", type=float, default=2.0)
    ap.add_argument("--json", default=str(ROOT / "runs/faults-failsafes.json"))
    ap.add_argument("--out", default=str(ROOT / "docs/figures/faults-failsafes.png"))
    args = ap.parse_args(argv)
    end = endurance()
    print(f"endurance: {end['events']}", flush=True)
    drops = []
    for o in [float(x) for x in args.outages.split(",") if x.strip()]:
        for seed in range(args.seeds):
            drops.append(dropout(o, seed, args.wind, args.gust))
            print(drops[-1], flush=True)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"endurance": end, "dropouts": drops}, indent=1))
    defaults = Vehicle().params
    figure(end, drops, Path(args.out), defaults["BATT_LOW_VOLT"], defaults["BATT_CRT_VOLT"])
    print(tables(end, drops))
    return 0


if __name__ == "__main__":
    sys.exit(main())
