"""`xdrone mission FILE.toml`: run a scripted mission and check its expectations (exit 1 when one fails)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

RESULTS = ("session.tlog", "report.json", "flight.json", "decisions.csv")
"""What a mission writes into its folder, and so what --force would overwrite."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone mission`."""
    p.add_argument("file", type=Path, metavar="FILE.toml", help="scenario file (docs: mission_files/*.toml)")
    add_output_arguments(p, "runs/mission-<name>-<time>")
    p.add_argument("--connect", "--link", dest="link", action="append", default=[], metavar="CONN",
                   help="extra vehicle link for your own ground station, repeatable, e.g. udpout:127.0.0.1:14550 "
                        "for QGroundControl (default: none)")


def add_output_arguments(p: argparse.ArgumentParser, default_out: str) -> None:
    """--out, --force, --console and --quiet: shared by `xdrone mission` and `xdrone demo`."""
    p.add_argument("--out", type=Path, default=None, metavar="FOLDER", help=f"output folder (default {default_out})")
    p.add_argument("--force", action="store_true",
                   help="write into an --out folder that holds an earlier run, overwriting it (default: refuse)")
    p.add_argument("--console", action=argparse.BooleanOptionalAction, default=None,
                   help="show the ground station's console view live (default: off for mission, on for demo)")
    p.add_argument("--quiet", action="store_true",
                   help="print no explanation lines (default: one short line per decision as it comes, "
                        "when there is no console)")
    p.add_argument("--review", action=argparse.BooleanOptionalAction, default=True,
                   help="write review.html beside the tlog (default: on; --no-review saves 2-3 s a mission in "
                        "campaigns; `xdrone review` makes it later)")


def run(args: argparse.Namespace) -> int:
    """Validate, fly, report."""
    from xdrone.folder_options import check_run_folder
    from xdrone.scenario.file import load_scenario

    if args.out is not None:
        check_run_folder(args.out, args.force, RESULTS, "the mission's logs and report")
    scenario = load_scenario(args.file)
    out = args.out or Path("runs") / f"mission-{scenario.mission.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    report = fly_scenario(scenario, out, console=bool(args.console), extra_links=args.link, quiet=args.quiet,
                          review=args.review)
    return 0 if report["passed"] else 1


def fly_scenario(scenario, out: Path, console: bool = False, extra_links: list[str] | None = None,
                 quiet: bool = False, review: bool = True) -> dict:
    """Run one scenario, write report.json, decisions.csv, path.png and review.html, print the checks; return the report.

    Without the console (and without `quiet`) each explanation's short form is printed as the station sends it.
    """
    from xdrone.scenario.figure import mission_figure
    from xdrone.scenario.launcher import run_scenario
    from xdrone.scenario.report import build_report, write_report

    drawn = f" (drawn at random: {', '.join(scenario.drawn)})" if scenario.drawn else ""
    print(f"mission {scenario.mission.name}: {scenario.mission.task} search with {scenario.model_path}{drawn}", flush=True)
    run = run_scenario(scenario, out, console=console, extra_links=extra_links, show_texts=not (console or quiet))
    report = build_report(scenario, run)

    from introspection.sentences import plural

    fig = mission_figure(run.tlog, scenario.world.size, out / "path.png",
                         f"{scenario.mission.name}: {plural(report['steps'], 'step')}, {plural(report['finds'], 'find')}",
                         scenario.mailbox_list(), flown_steps(run.flight_log)) if run.tlog.exists() else None
    report["artefacts"]["figure"] = str(fig) if fig else None
    report["artefacts"]["review"] = review_page(run.tlog, out / "review.html") if review else None
    report["drawn"] = list(scenario.drawn)
    path = write_report(report, out / "report.json")
    print(summary_line(report, scenario.faults is not None))
    for c in report["checks"]:
        print(check_line(c))
    if report["child_failure"]:
        print(f"  mission ended early: {report['child_failure']}")
    if report["pilot_error"]:
        print(f"  pilot: {report['pilot_error']}")
    print(f"report: {path}")
    if report["artefacts"].get("review"):
        print(f"review: {report['artefacts']['review']} (open it in a browser: every step, its explanation and telemetry)")
    if report["artefacts"].get("decisions_csv"):
        print(f"decisions: {report['artefacts']['decisions_csv']} (one row per decision, with its sentences)")
    print(f"output: {out}")
    return report


def review_page(tlog: Path, page: Path) -> str | None:
    """The flight review page beside the tlog (`xdrone review`); a log it cannot read costs the page, not the mission."""
    if not tlog.exists():
        return None
    from xdrone.review import write_review

    try:
        return str(write_review(tlog, page))
    except (ValueError, OSError) as exc:
        print(f"  review page not written: {exc}")
        return None


def flown_steps(flight_log: Path) -> list[dict] | None:
    """The pilot's flown steps from its flight log, or None when it wrote none."""
    import json

    return json.loads(flight_log.read_text())["steps"] if flight_log.exists() else None


BOUNDS = {"found within steps": "at most {} steps", "min finds": "at least {}", "min explanations": "at least {}",
          "pilot finished": "exit code {}"}
"""How a check's expected value reads: where it is a bound, the bound's word."""


def readable(value: object) -> str:
    """A check's value as text: a dict as 'key value' pairs, an empty list as 'none', True/False as yes/no."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, dict):
        return ", ".join(named(k, readable(v)) for k, v in value.items())
    if isinstance(value, list | tuple):
        return "; ".join(map(str, value)) if value else "none"
    return "none" if value is None else str(value)


UNITS = {"_m": "m", "_s": "s"}
"""A value's unit from its key's ending (excursion_m -> "excursion 0.0 m")."""


def named(key: str, text: str) -> str:
    """'key value' with the key in words and its unit after the value."""
    for ending, unit in UNITS.items():
        if key.endswith(ending):
            return f"{key[:-len(ending)].replace('_', ' ')} {text} {unit}"
    return f"{key.replace('_', ' ')} {text}"


def check_line(c: dict) -> str:
    """One check as an indented line: "[PASS] found within steps: at most 60 steps, got 38 (the find at step 37)"."""
    expected = BOUNDS.get(c["name"], "{}").format(readable(c["expected"]))
    got = readable(c["actual"])
    if c["name"] == "found within steps" and isinstance(c["actual"], int):
        got = f"{c['actual']} (the find at step {c['actual'] - 1})"
    return f"  [{'PASS' if c['passed'] else 'FAIL'}] {c['name']}: {expected}, got {got}"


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
