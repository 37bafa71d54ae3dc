"""`xdrone demo`: the default scripted missions with the shipped models, the console view live."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

MISSIONS = Path(__file__).resolve().parents[2] / "mission_files"
DEFAULT = ("demo-episodic.toml", "demo-non-episodic.toml")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone demo`."""
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/demo-<time>)")
    p.add_argument("--no-console", action="store_true", help="no live view: the explanations go as lines into each mission's station.log")


def run(args: argparse.Namespace) -> int:
    """Fly the episodic search, then the short non-episodic run; print where the outputs are."""
    from xdrone.commands.mission import fly_scenario
    from xdrone.scenario.file import load_scenario

    out = args.out or Path("runs") / f"demo-{time.strftime('%Y%m%d-%H%M%S')}"
    t0 = time.monotonic()
    passed = True
    for name in DEFAULT:
        scenario = load_scenario(MISSIONS / name)
        report = fly_scenario(scenario, out / scenario.mission.name, console=not args.no_console)
        passed &= report["passed"]
    print(f"demo finished in {time.monotonic() - t0:.0f} s; outputs: {out}  "
          f"(report.json, path.png and session.tlog per mission; `xdrone replay {out}/demo-episodic/session.tlog`)")
    return 0 if passed else 1
