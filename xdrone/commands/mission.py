"""`xdrone mission FILE.toml`: run a scripted mission and check its expectations (exit 1 when one fails)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone mission`."""
    p.add_argument("file", type=Path, metavar="FILE.toml", help="scenario file")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/mission-<name>-<time>)")
    p.add_argument("--console", action="store_true", help="show the ground station's console view live")
    p.add_argument("--link", action="append", default=[], metavar="CONN",
                   help="extra vehicle link for your own ground station, e.g. udpin:127.0.0.1:14550")


def run(args: argparse.Namespace) -> int:
    """Validate, fly, report."""
    from xdrone.scenario.file import load_scenario

    scenario = load_scenario(args.file)
    out = args.out or Path("runs") / f"mission-{scenario.mission.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    report = fly_scenario(scenario, out, console=args.console, extra_links=args.link)
    return 0 if report["passed"] else 1


def fly_scenario(scenario, out: Path, console: bool = False, extra_links: list[str] | None = None) -> dict:
    """Run one scenario, write report.json and path.png, print the checks; return the report."""
    from xdrone.scenario.figure import mission_figure
    from xdrone.scenario.launcher import run_scenario
    from xdrone.scenario.report import build_report, write_report

    drawn = f" (drawn at random: {', '.join(scenario.drawn)})" if scenario.drawn else ""
    print(f"mission {scenario.mission.name}: {scenario.mission.task} search with {scenario.model_path}{drawn}", flush=True)
    run = run_scenario(scenario, out, console=console, extra_links=extra_links)
    report = build_report(scenario, run)
    import json

    from introspection.sentences import plural

    flown = json.loads(run.flight_log.read_text())["steps"] if run.flight_log.exists() else None
    fig = mission_figure(run.tlog, scenario.world.size, out / "path.png",
                         f"{scenario.mission.name}: {plural(report['steps'], 'step')}, {plural(report['finds'], 'find')}",
                         scenario.mailbox_list(), flown) if run.tlog.exists() else None
    report["artefacts"]["figure"] = str(fig) if fig else None
    report["drawn"] = list(scenario.drawn)
    path = write_report(report, out / "report.json")
    print(summary_line(report, scenario.faults is not None))
    for c in report["checks"]:
        print(f"  [{'PASS' if c['passed'] else 'FAIL'}] {c['name']}: expected {c['expected']}, got {c['actual']}")
    if report["child_failure"]:
        print(f"  mission ended early: {report['child_failure']}")
    if report["pilot_error"]:
        print(f"  pilot: {report['pilot_error']}")
    print(f"report: {path}")
    print(f"output: {out}")
    return report


def summary_line(report: dict, faults: bool = False) -> str:
    """The report in one line: "38 steps, 1 find, 0 refused moves, 12 explanations, 4.1 s; ended by episodes"."""
    from introspection.sentences import plural

    lost = f", {plural(report['lost_decisions'], 'decision')} lost on the links" if faults else ""
    line = (f"{plural(report['steps'], 'step')}, {plural(report['finds'], 'find')}, "
            f"{plural(report['refused_moves'], 'refused move')}, {plural(report['explanations'], 'explanation')}"
            f"{lost}, {report['wall_time_s']:.1f} s")
    if report.get("ended_by"):
        line += f"; ended by {report['ended_by']}"
    if report.get("end_line"):
        line += f" ({report['end_line']})"
    return line
