"""Weather campaign: flights in steady wind from 8 directions with gusts, and the takeoff wind limit.

Part 1 (the sweep) flies `xdrone vehicle --wind-speed S --wind-dir D --wind-gust G --speedup max` with
pymavlink (tests/faults_plans.weather_flight: eight 1 m moves at the centre, then the downwind fence
line held and flown along, then a landing), measuring on the simulation's TRUE position (SIM_STATE):
completion, the 1 m move's settle time (to 0.1 m) and overshoot, the largest excursion outside the fence.
Part 2 (the limit) takes off in-process in stronger wind, 8 directions, gusts, and records the largest
lean of the first 10 s and whether the climb ended at 5 m within 1 m of where it started: the data
TKOFF_WIND_MAX is chosen from.

    .venv/bin/python bench/faults_weather.py                  # the full campaign (~4 min on 2 cores)
    .venv/bin/python bench/faults_weather.py --speeds 0,8 --dirs 2 --limit-speeds ""   # a quick look

Writes docs/figures/faults-weather.png and runs/faults-weather.json; prints the tables of docs/faults/weather.md.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from faults_plans import weather_flight  # noqa: E402
from faults_support import Autotest  # noqa: E402

FENCE_MARGIN_M = 1.0


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def sweep(speeds, dirs, gusts, seed: int) -> list[dict]:
    """Part 1: one real vehicle per (speed, direction, gust)."""
    out = []
    for s in speeds:
        for g in gusts:
            for k in range(dirs):
                d = 360.0 * k / dirs
                args = ["--wind-speed", f"{s:g}", "--wind-dir", f"{d:g}", "--wind-gust", f"{g:g}",
                        "--sensor-seed", str(seed + k), "--stream-cap", "5000"]
                rec = {"speed": s, "dir": d, "gust": g, "completed": False}
                t0 = time.monotonic()
                at = None
                try:
                    at = Autotest(*args)
                    at.set_param("SR_BUDGET_BPS", 0)  # SIM_STATE at 20 Hz simulated: no bandwidth cap on this link
                    # the sweep is about the flight, not the takeoff limit (part 2 keeps the real one): 8 m/s with
                    # 3 m/s gusts is over the default 10 m/s about one instant in four (tests/test_vehicle_weather.py)
                    at.set_param("TKOFF_WIND_MAX", 15)
                    rec.update(weather_flight(at, d))
                    rec["completed"] = True
                except Exception as exc:  # a failed flight is a result, not a crash of the bench
                    rec["error"] = f"{type(exc).__name__}: {exc}"[:300]
                    if at is not None:
                        rec["excursion_m"] = at.max_excursion
                finally:
                    if at is not None:
                        at.close()
                rec["wall_s"] = round(time.monotonic() - t0, 1)
                print(f"wind {s:g} m/s from {d:3.0f} gust {g:g}: "
                      + (f"settle median {statistics.median(rec['settle_s']):.2f} s, overshoot max "
                         f"{max(rec['overshoot_m']):.3f} m, excursion {rec['excursion_m']:.3f} m"
                         if rec["completed"] else f"FAILED {rec.get('error')}"), flush=True)
                out.append(rec)
    return out


def takeoff_limit(speeds, dirs: int, gust: float, seeds: int, control_rate_hz: float | None = None,
                  quiet: bool = False) -> list[dict]:
    """Part 2: in-process takeoffs in strong wind; the largest lean and whether the climb held its place."""
    from autopilot.modes import GUIDED
    from autopilot.vehicle import Vehicle, VehicleConfig
    from flightsim.wind import WindConfig

    out = []
    for s in speeds:
        for seed in range(seeds):
            for k in range(dirs):
                d = 360.0 * k / dirs
                cfg = VehicleConfig(start_ne=(20.0, 20.0),
                                    wind=WindConfig(speed_mps=s, from_deg=d, gust_sigma_mps=gust, seed=100 + seed))
                if control_rate_hz is not None:
                    cfg.control_rate_hz = control_rate_hz
                v = Vehicle(cfg)
                v.params.set("TKOFF_WIND_MAX", 0)  # measuring what happens without the limit
                v.run_for(2.5)
                assert v.set_mode(GUIDED).ok and v.arm().ok and v.takeoff(5.0).ok
                lean = 0.0
                for _ in range(100):
                    v.run_for(0.1)
                    r, p, _ = v.true_inertial()[0]
                    lean = max(lean, math.degrees(math.acos(max(-1.0, min(1.0, math.cos(r) * math.cos(p))))))
                n, e, dd = v.true_position_ned()
                ok = abs(dd + 5.0) < 0.5 and math.hypot(n - 20.0, e - 20.0) < 1.0
                out.append({"speed": s, "dir": d, "gust": gust, "seed": seed, "lean_deg": lean, "ok": ok})
        rows = [r for r in out if r["speed"] == s]
        if not quiet:
            print(f"takeoff in {s:g} m/s, gust {gust:g}: {sum(r['ok'] for r in rows)}/{len(rows)} held, lean max "
                  f"{max(r['lean_deg'] for r in rows):.0f} deg", flush=True)
    return out


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def tables(flights: list[dict], limit: list[dict]) -> str:
    """The markdown tables of docs/faults/weather.md."""
    lines = ["| wind (m/s) | gust (m/s) | flights completed | settle median (s) | settle p95 (s) | not settled in 4 s "
             "| overshoot median (m) | overshoot max (m) | largest excursion (m) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in sorted({f["speed"] for f in flights}):
        for g in sorted({f["gust"] for f in flights}):
            rows = [f for f in flights if f["speed"] == s and f["gust"] == g]
            if not rows:
                continue
            done = [f for f in rows if f["completed"]]
            st = [x for f in done for x in f["settle_s"]]
            ov = [x for f in done for x in f["overshoot_m"]]
            exc = max(f.get("excursion_m", 0.0) for f in rows)
            if st:
                lines.append(f"| {s:g} | {g:g} | {len(done)}/{len(rows)} | {statistics.median(st):.2f} | "
                             f"{_pct(st, 0.95):.2f} | {sum(x >= 4.0 for x in st)}/{len(st)} | "
                             f"{statistics.median(ov):.3f} | {max(ov):.3f} | {exc:.3f} |")
            else:
                lines.append(f"| {s:g} | {g:g} | 0/{len(rows)} | - | - | - | - | - | {exc:.3f} |")
    if limit:
        lines += ["", "| wind (m/s) | gust (m/s) | takeoffs that held | lean median (deg) | lean max (deg) |",
                  "|---|---|---|---|---|"]
        for s in sorted({r["speed"] for r in limit}):
            rows = [r for r in limit if r["speed"] == s]
            leans = [r["lean_deg"] for r in rows]
            lines.append(f"| {s:g} | {rows[0]['gust']:g} | {sum(r['ok'] for r in rows)}/{len(rows)} | "
                         f"{statistics.median(leans):.0f} | {max(leans):.0f} |")
    return "\n".join(lines)


def figure(flights: list[dict], limit: list[dict], path: Path) -> None:
    """Settle time and overshoot of the 1 m move against wind speed (per gust level), and the takeoff lean."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 3 if limit else 2
    fig, axes = plt.subplots(1, panels, figsize=(4.6 * panels, 3.8))
    speeds = sorted({f["speed"] for f in flights})
    for g in sorted({f["gust"] for f in flights}):
        med, lo, hi, om, ox = [], [], [], [], []
        for s in speeds:
            done = [f for f in flights if f["speed"] == s and f["gust"] == g and f["completed"]]
            st = [x for f in done for x in f["settle_s"]] or [math.nan]
            ov = [x for f in done for x in f["overshoot_m"]] or [math.nan]
            med.append(statistics.median(st))
            lo.append(_pct(st, 0.05))
            hi.append(_pct(st, 0.95))
            om.append(statistics.median(ov))
            ox.append(max(ov))
        line, = axes[0].plot(speeds, med, "o-", label=f"gust {g:g} m/s (median)")
        axes[0].fill_between(speeds, lo, hi, alpha=0.2, color=line.get_color())
        axes[1].plot(speeds, om, "o-", color=line.get_color(), label=f"gust {g:g} m/s median")
        axes[1].plot(speeds, ox, "^--", color=line.get_color(), label=f"gust {g:g} m/s max")
    axes[0].set(xlabel="steady wind (m/s), 8 directions", ylabel="settle time to 0.1 m (s)",
                title="1 m move: settle time (band: 5-95 %)")
    axes[1].set(xlabel="steady wind (m/s), 8 directions", ylabel="overshoot (m)", title="1 m move: overshoot")
    for ax in axes[:2]:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if limit:
        ls = sorted({r["speed"] for r in limit})
        axes[2].plot(ls, [max(r["lean_deg"] for r in limit if r["speed"] == s) for s in ls], "o-", label="max")
        axes[2].plot(ls, [statistics.median(r["lean_deg"] for r in limit if r["speed"] == s) for s in ls], "s-",
                     label="median")
        axes[2].axhline(30.0, color="k", lw=0.8, ls=":", label="ANGLE_MAX 30 deg")
        axes[2].axvline(10.0, color="r", lw=0.8, ls="--", label="TKOFF_WIND_MAX 10 m/s")
        axes[2].set(xlabel="steady wind (m/s)", ylabel="lean in the first 10 s (deg)",
                    title=f"takeoff, gust {limit[0]['gust']:g} m/s")
        axes[2].grid(alpha=0.3)
        axes[2].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", default="0,2,4,6,8", help="steady wind speeds, m/s")
    ap.add_argument("--dirs", type=int, default=8, help="directions, evenly spaced from north")
    ap.add_argument("--gusts", default="0,1.5,3", help="gust strengths (1 sigma, SIM_WIND_TURB), m/s")
    ap.add_argument("--seed", type=int, default=0, help="first sensor seed")
    ap.add_argument("--limit-speeds", default="8,10,12,14,16", help="wind speeds of the takeoff-limit part")
    ap.add_argument("--limit-gust", type=float, default=3.0)
    ap.add_argument("--limit-seeds", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "docs/figures/faults-weather.png"))
    ap.add_argument("--json", default=str(ROOT / "runs/faults-weather.json"))
    args = ap.parse_args(argv)
    flights = sweep(_floats(args.speeds), args.dirs, _floats(args.gusts), args.seed)
    limit = takeoff_limit(_floats(args.limit_speeds), args.dirs, args.limit_gust, args.limit_seeds)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"flights": flights, "limit": limit}, indent=1))
    figure(flights, limit, Path(args.out))
    print(tables(flights, limit))
    bad = [f for f in flights if not f["completed"] or f.get("excursion_m", 0.0) > FENCE_MARGIN_M]
    print(f"\n{len(flights) - len(bad)}/{len(flights)} flights completed within FENCE_MARGIN; figure {args.out}, "
          f"data {args.json}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
