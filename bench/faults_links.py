"""Link-fault campaign: seeded missions with link faults on every link, against the loss rate.

    .venv/bin/python bench/faults_links.py                      # loss 0,5,10,20,30 %, 20 seeds each
    .venv/bin/python bench/faults_links.py --seeds 3 --losses 0,20

Each seed is one short episodic mission (bench's own layout: a start cell and a mailbox 5 to 9
cells away, drawn from the seed) flown by the shipped episodic agent with the vehicle, the
station and the pilot as processes. Per seed it is flown once without relays (the baseline)
and once per loss rate with a relay on every link: that loss, 100 ms latency, 20 ms jitter, the
seed's own fault pattern. Measured per condition: missions completed (the pilot finished, no
process died, every decision in the tlog or counted as lost, no move executed twice), lost
decisions, moves executed twice, and the extra wall time against the same seed's baseline.

Writes results.json and every mission's folder under runs/bench-faults-links-<time>/, the figure
docs/figures/faults-links.png, and the table into docs/faults/links.md (between its markers).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from doc_table import write_between_markers  # noqa: E402  (bench/ is the script's folder)
from xdrone.scenario.file import FaultsTable, load_scenario  # noqa: E402
from xdrone.scenario.launcher import run_scenario  # noqa: E402
from xdrone.scenario.report import build_report, write_report  # noqa: E402

BASE = ROOT / "mission_files" / "faults-lossy.toml"
FIGURE = ROOT / "docs" / "figures" / "faults-links.png"
DOC = ROOT / "docs" / "faults" / "links.md"


def layout(seed: int) -> tuple[list[int], list[float]]:
    """The seed's start cell and mailbox (north, east): 5 to 9 cells apart, inside the square."""
    rng = random.Random(f"faults-links/{seed}")
    while True:
        x, y = rng.randrange(8, 32), rng.randrange(8, 32)
        dx, dy = rng.randint(-9, 9), rng.randint(-9, 9)
        if 5 <= abs(dx) + abs(dy) <= 9 and 0 <= x + dx < 40 and 0 <= y + dy < 40:
            return [x, y], [x + dx + 0.5, y + dy + 0.5]


def fly(seed: int, loss: float | None, out: Path) -> dict:
    """One mission: no relays when `loss` is None, else `loss` % with 100 ms +- 20 ms on every link."""
    s = load_scenario(BASE)
    s.mission.seed = seed
    s.mission.name = f"seed{seed}-" + ("direct" if loss is None else f"loss{loss:g}")
    s.flight.start, mailbox = layout(seed)
    s.world.mailboxes = [mailbox]
    s.expect.found_within_steps = 60
    s.faults = None if loss is None else FaultsTable(loss=loss, latency="100ms", jitter="20ms", seed=seed)
    t0 = time.monotonic()
    run = run_scenario(s, out)
    report = build_report(s, run)
    write_report(report, out / "report.json")
    d, m = report["decisions"], report["moves"] or {}
    completed = run.pilot_code == 0 and not run.child_failure and d["accounted"] \
        and m.get("moves_executed_twice", 0) == 0 and m.get("unexpected_targets", 0) == 0
    return {"seed": seed, "loss": loss, "completed": completed, "passed": report["passed"],
            "steps": report["steps"], "finds": report["finds"], "lost": d["lost"], "flown": d["flown"],
            "lost_before_vehicle": d.get("lost_before_vehicle"), "lost_after_vehicle": d.get("lost_after_vehicle"),
            "twice": m.get("moves_executed_twice"), "unexpected": m.get("unexpected_targets"),
            "wall_s": round(time.monotonic() - t0, 2), "pilot_error": report["pilot_error"],
            "child_failure": report["child_failure"], "out": str(out)}


def summarise(rows: list[dict], losses: list[float]) -> list[dict]:
    """One line per loss rate; extra wall time paired with the seed's direct flight."""
    direct = {r["seed"]: r["wall_s"] for r in rows if r["loss"] is None}
    out = []
    for loss in [None, *losses]:
        rs = [r for r in rows if r["loss"] == loss]
        if not rs:
            continue
        lost_pct = [100 * r["lost"] / r["flown"] for r in rs if r["flown"]]
        extra = [r["wall_s"] - direct[r["seed"]] for r in rs if r["seed"] in direct]
        out.append({"loss": loss, "missions": len(rs), "completed": sum(r["completed"] for r in rs),
                    "found": sum(r["finds"] > 0 for r in rs), "twice": sum(r["twice"] or 0 for r in rs),
                    "lost_pct_mean": statistics.fmean(lost_pct) if lost_pct else 0.0,
                    "lost_pct_min": min(lost_pct, default=0.0), "lost_pct_max": max(lost_pct, default=0.0),
                    "lost": sum(r["lost"] for r in rs), "flown": sum(r["flown"] for r in rs),
                    "extra_s_mean": statistics.fmean(extra) if extra else None,
                    "extra_s_min": min(extra, default=None), "extra_s_max": max(extra, default=None),
                    "wall_s_mean": statistics.fmean(r["wall_s"] for r in rs)})
    return out


def table(summary: list[dict]) -> str:
    """The markdown table of the summary."""
    lines = ["| links | missions completed | mailbox found | decisions lost (mean, min-max per mission) | "
             "moves executed twice | extra wall time per mission (mean, min-max) |", "|---|---|---|---|---|---|"]
    for s in summary:
        name = "direct (no relay)" if s["loss"] is None else f"{s['loss']:g} % loss, 100 +- 20 ms"
        extra = "-" if s["loss"] is None or s["extra_s_mean"] is None else f"{s['extra_s_mean']:+.1f} s ({s['extra_s_min']:+.1f} to {s['extra_s_max']:+.1f})"
        lost = f"{s['lost']}/{s['flown']} = {s['lost_pct_mean']:.0f} % ({s['lost_pct_min']:.0f}-{s['lost_pct_max']:.0f} %)"
        lines.append(f"| {name} | {s['completed']}/{s['missions']} | {s['found']}/{s['missions']} | {lost} | "
                     f"{s['twice']} | {extra} |")
    return "\n".join(lines)


def figure(summary: list[dict], path: Path) -> None:
    """Completion, lost decisions and extra wall time against the loss rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [s for s in summary if s["loss"] is not None]
    x = [s["loss"] for s in rows]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), dpi=110)
    axes[0].plot(x, [100 * s["completed"] / s["missions"] for s in rows], "o-", color="tab:green")
    axes[0].set_ylim(0, 105)
    axes[0].set_ylabel("missions completed (%)")
    for ax, key, label, colour in ((axes[1], "lost_pct", "decisions lost (% per mission)", "tab:red"),
                                   (axes[2], "extra_s", "extra wall time vs direct (s)", "tab:blue")):
        if any(s[f"{key}_mean"] is None for s in rows):
            continue
        mean = [s[f"{key}_mean"] for s in rows]
        lo = [s[f"{key}_mean"] - s[f"{key}_min"] for s in rows]
        hi = [s[f"{key}_max"] - s[f"{key}_mean"] for s in rows]
        ax.errorbar(x, mean, yerr=[lo, hi], fmt="o-", capsize=4, color=colour)
        ax.set_ylabel(label)
    for ax in axes:
        ax.set_xlabel("loss per link and direction (%), 100 ms +- 20 ms")
        ax.grid(alpha=0.3)
    n = rows[0]["missions"] if rows else 0
    fig.suptitle(f"Link faults on every link: {n} seeded missions per point (bars: min-max)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def write_doc_table(text: str, meta: str) -> None:
    """Put the table between the markers of docs/faults/links.md."""
    write_between_markers(DOC, "faults_links", text, meta)


def main(argv: list[str] | None = None) -> int:
    """Fly every seed and condition; write the results, the figure and the table; exit 1 unless all completed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeded missions per condition (default 20)")
    ap.add_argument("--losses", default="0,5,10,20,30", help="loss rates in percent (default 0,5,10,20,30)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default runs/bench-faults-links-<time>)")
    ap.add_argument("--no-figure", action="store_true", help="do not write the figure and the docs table")
    ap.add_argument("--no-direct", action="store_true", help="skip the flights without relays (no extra wall time)")
    args = ap.parse_args(argv)
    losses = [float(v) for v in args.losses.split(",") if v.strip()]
    out = args.out or ROOT / "runs" / f"bench-faults-links-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    t0 = time.monotonic()
    for seed in range(1, args.seeds + 1):
        for loss in ([] if args.no_direct else [None]) + losses:
            name = "direct" if loss is None else f"loss{loss:g}"
            row = fly(seed, loss, out / f"seed{seed}-{name}")
            rows.append(row)
            print(f"seed {seed:2d} {name:8s}: {'completed' if row['completed'] else 'FAILED   '} {row['steps']:3d} steps, "
                  f"{row['lost']:2d} decisions lost, {row['twice']} twice, {row['wall_s']:6.1f} s"
                  + (f"  ({row['pilot_error'] or row['child_failure']})" if not row["completed"] else ""), flush=True)
            (out / "results.json").write_text(json.dumps({"rows": rows}, indent=1))
    summary = summarise(rows, losses)
    meta = (f"Measured {time.strftime('%Y-%m-%d')} with `.venv/bin/python bench/faults_links.py --seeds {args.seeds} "
            f"--losses {args.losses}` ({time.monotonic() - t0:.0f} s wall, load average "
            f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the end).")
    (out / "results.json").write_text(json.dumps({"rows": rows, "summary": summary, "meta": meta}, indent=1))
    text = table(summary)
    print("\n" + text + "\n\n" + meta)
    if not args.no_figure:
        figure(summary, FIGURE)
        write_doc_table(text, meta)
        print(f"figure: {FIGURE}")
    print(f"output: {out}")
    ok = all(r["completed"] for r in rows)
    print(f"faults_links: {sum(r['completed'] for r in rows)}/{len(rows)} missions completed")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
