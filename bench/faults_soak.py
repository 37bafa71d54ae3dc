"""Soak campaign: two simulated hours of non-episodic flight at --speedup max.

    .venv/bin/python bench/faults_soak.py                 # 2 simulated hours
    .venv/bin/python bench/faults_soak.py --sim-minutes 5 # a short one

The mission mission_files/soak-non-episodic.toml (vehicle, station with its tlog, pilot flying the
shipped non-episodic agent) is flown for enough moves to cover the simulated time asked for
(SIM_S_PER_MOVE a move; the flight's real span is measured and reported). Every SAMPLE_S
wall-clock seconds the resident memory (VmRSS) of the vehicle, the station and the pilot is read
with the vehicle's simulated time. Checked at the end:

- memory: each process's largest RSS after the first WARMUP_S simulated seconds of flight is at
  most 10 % above its RSS at that point;
- every decision the pilot made is in the station's tlog;
- `xdrone replay` of the tlog regenerates exactly the texts the station sent live.

Writes runs/bench-faults-soak-<time>/ (the mission's folder, memory.csv, soak.json), the figure
docs/figures/faults-soak.png and the table into docs/faults/soak.md (between its markers).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from doc_table import write_between_markers  # noqa: E402  (bench/ is the script's folder)
from xdrone.scenario.file import load_scenario  # noqa: E402
from xdrone.scenario.launcher import run_scenario  # noqa: E402
from xdrone.scenario.memory import memory_growth  # noqa: E402
from xdrone.scenario.report import build_report, write_report  # noqa: E402

MISSION = ROOT / "mission_files" / "soak-non-episodic.toml"
FIGURE = ROOT / "docs" / "figures" / "faults-soak.png"
DOC = ROOT / "docs" / "faults" / "soak.md"
SIM_S_PER_MOVE = 1.87
"""Simulated seconds one move takes in lockstep (measured: 560 s for 300 moves)."""
WARMUP_S = 600.0
"""Simulated seconds of flight before memory growth is judged (the campaign's 10 minutes)."""
GROWTH_LIMIT = 0.10
SAMPLE_S = 2.0
PROCESSES = ("vehicle", "station", "pilot")
XDRONE = [sys.executable, "-m", "xdrone.cli"]


def replay_matches_live(tlog: Path, sysid: int, work: Path) -> tuple[bool, int, int]:
    """`xdrone replay TLOG --json`: (regenerated texts == live texts, live count, decisions)."""
    doc_path = work / "replay.json"
    res = subprocess.run([*XDRONE, "replay", str(tlog), "--json", str(doc_path)], capture_output=True, text=True,
                         timeout=1800)
    if res.returncode != 0:
        return False, 0, 0
    doc = json.loads(doc_path.read_text())
    live = [t["text"] for t in doc["statustexts"] if (t["sysid"], t["compid"]) == (sysid, 190)]
    regenerated = [text for d in doc["decisions"] for text in (d["short"], d["long"])]
    return live == regenerated and bool(live), len(live), doc["summary"]["decisions"]


def soak(sim_minutes: float, out: Path, sample_s: float = SAMPLE_S, warmup_s: float = WARMUP_S) -> dict:
    """Fly the soak mission for `sim_minutes` of simulated flight; return the measurements and checks."""
    s = load_scenario(MISSION)
    s.run.steps = max(10, math.ceil(sim_minutes * 60 / SIM_S_PER_MOVE))
    s.mission.timeout_s = 86_400
    t0 = time.monotonic()
    run = run_scenario(s, out / "mission", memory_period_s=sample_s)
    report = build_report(s, run)
    write_report(report, out / "mission" / "report.json")
    flown = json.loads(run.flight_log.read_text())["steps"] if run.flight_log.exists() else []
    start = flown[0]["time_s"] - SIM_S_PER_MOVE if flown else 0.0
    span = flown[-1]["time_s"] - start if flown else 0.0
    growth = memory_growth(run.memory, PROCESSES, start + warmup_s)
    same, live_texts, replayed = replay_matches_live(run.tlog, s.station.sysid, out) if run.tlog.exists() else (False, 0, 0)
    d = report["decisions"]
    checks = {
        "pilot finished": run.pilot_code == 0 and not run.child_failure,
        "memory growth <= 10 % after warm-up": all(g["growth"] is not None and g["growth"] <= GROWTH_LIMIT
                                                   for g in growth.values()),
        "every decision in the tlog": bool(flown) and d["lost"] == 0 and d["in_tlog"] == d["flown"] == len(flown),
        "replay identical to live": same and replayed == len(flown),
    }
    with open(out / "memory.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["wall_s", "sim_s", *[f"{p}_rss_kb" for p in PROCESSES]])
        for m in run.memory:
            w.writerow([m.wall_s, m.sim_s, *[m.rss_kb.get(p, "") for p in PROCESSES]])
    return {"moves": len(flown), "sim_span_s": round(span, 1), "flight_start_s": start, "finds": report["finds"],
            "wall_s": round(time.monotonic() - t0, 1), "samples": len(run.memory), "growth": growth,
            "decisions": d, "live_texts": live_texts, "replayed_decisions": replayed, "checks": checks,
            "pilot_error": run.pilot_error, "child_failure": run.child_failure,
            "memory": [(m.sim_s, m.rss_kb) for m in run.memory]}


def table(r: dict) -> str:
    """Markdown: one row per process, then the checks."""
    lines = ["| process | RSS at 10 simulated min | largest after | at the end | growth |", "|---|---|---|---|---|"]
    for name, g in r["growth"].items():
        if g["base_kb"] is None:
            lines.append(f"| {name} | - | - | - | flight shorter than the warm-up |")
            continue
        lines.append(f"| {name} | {g['base_kb'] / 1024:.1f} MiB | {g['max_kb'] / 1024:.1f} MiB | "
                     f"{g['last_kb'] / 1024:.1f} MiB | {100 * g['growth']:+.1f} % |")
    lines += ["", "| check | result |", "|---|---|"]
    lines += [f"| {name} | {'pass' if ok else 'FAIL'} |" for name, ok in r["checks"].items()]
    return "\n".join(lines)


def figure(r: dict, path: Path, warmup_s: float = WARMUP_S) -> None:
    """RSS of each process against simulated flight time, the warm-up marked and the 10 % band of each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.2), dpi=110)
    start = r["flight_start_s"]
    for name, colour in zip(PROCESSES, ("tab:blue", "tab:orange", "tab:green")):
        pts = [((t - start) / 60, kb[name] / 1024) for t, kb in r["memory"] if t is not None and name in kb]
        if not pts:
            continue
        ax.plot(*zip(*pts), color=colour, lw=1.3, label=name)
        base = r["growth"][name]["base_kb"]
        if base:
            ax.axhline(base * (1 + GROWTH_LIMIT) / 1024, color=colour, ls=":", lw=1)
    ax.axvline(warmup_s / 60, color="0.5", ls="--", lw=1, label="end of warm-up")
    ax.set_xlabel("simulated flight time (min)")
    ax.set_ylabel("resident memory (MiB)")
    ax.set_title(f"Soak: {r['moves']} moves, {r['sim_span_s'] / 3600:.2f} simulated h in {r['wall_s'] / 60:.1f} wall "
                 f"min (dotted: +10 % of each at 10 min)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def write_doc_table(text: str, meta: str) -> None:
    """Put the table between the markers of docs/faults/soak.md."""
    write_between_markers(DOC, "faults_soak", text, meta)


def main(argv: list[str] | None = None) -> int:
    """Fly the soak; print and write the results; exit 1 when a check fails."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-minutes", type=float, default=120.0, help="simulated minutes of flight (default 120)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default runs/bench-faults-soak-<time>)")
    ap.add_argument("--no-figure", action="store_true", help="do not write the figure and the docs table")
    args = ap.parse_args(argv)
    out = args.out or ROOT / "runs" / f"bench-faults-soak-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    print(f"soak: {args.sim_minutes:g} simulated minutes ({math.ceil(args.sim_minutes * 60 / SIM_S_PER_MOVE)} moves), "
          f"output {out}", flush=True)
    r = soak(args.sim_minutes, out)
    meta = (f"Measured {time.strftime('%Y-%m-%d')} with `.venv/bin/python bench/faults_soak.py --sim-minutes "
            f"{args.sim_minutes:g}`: {r['moves']} moves, {r['finds']} finds, {r['sim_span_s']:.0f} simulated s in "
            f"{r['wall_s']:.0f} wall s, {r['samples']} memory samples; {r['decisions']['in_tlog']} of "
            f"{r['decisions']['flown']} decisions in the tlog, {r['live_texts']} live texts replayed "
            f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the end).")
    (out / "soak.json").write_text(json.dumps({**r, "meta": meta}, indent=1, default=str))
    text = table(r)
    print("\n" + text + "\n\n" + meta)
    if r["pilot_error"] or r["child_failure"]:
        print(f"pilot: {r['pilot_error']} {r['child_failure']}")
    if not args.no_figure:
        figure(r, FIGURE)
        write_doc_table(text, meta)
        print(f"figure: {FIGURE}")
    print(f"output: {out}")
    passed = sum(r["checks"].values())
    print(f"faults_soak: {passed}/{len(r['checks'])} checks passed over {r['sim_span_s'] / 3600:.2f} simulated h")
    return 0 if all(r["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
