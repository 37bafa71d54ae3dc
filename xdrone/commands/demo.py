"""`xdrone demo`: the default scripted missions with the shipped models, the console view live."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

DEFAULT = ("demo-episodic.toml", "demo-non-episodic.toml")


def mission_files() -> Path:
    """The shipped mission files and models: package data of xdrone, so an installed wheel finds them too."""
    from importlib.resources import files

    return Path(str(files("xdrone") / "mission_files"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone demo`."""
    from xdrone.commands.mission import add_output_arguments

    add_output_arguments(p, "runs/demo-<time>")
    p.set_defaults(console=True)
    p.epilog = ("With --no-console the explanations are printed one short line per decision, and each mission's "
                "station.log and decisions.csv hold the full sentences.")


def run(args: argparse.Namespace) -> int:
    """Fly the episodic search, then the short non-episodic run; print where the outputs are."""
    from xdrone.commands.mission import RESULTS, fly_scenario
    from xdrone.folder_options import check_run_folder
    from xdrone.scenario.file import load_scenario

    out = args.out or Path("runs") / f"demo-{time.strftime('%Y%m%d-%H%M%S')}"
    from xdrone.folder_options import check_folder

    check_folder(out, "--out", "the demo's missions")
    scenarios = [load_scenario(mission_files() / name) for name in DEFAULT]
    for s in scenarios:
        check_run_folder(out / s.mission.name, args.force, RESULTS, "the demo's missions")
    t0 = time.monotonic()
    passed = True
    for scenario in scenarios:
        report = fly_scenario(scenario, out / scenario.mission.name, console=args.console is not False,
                              quiet=args.quiet, review=args.review)
        passed &= report["passed"]
    print(f"demo finished in {time.monotonic() - t0:.0f} s; outputs: {out}  "
          f"(report.json, decisions.csv, path.png, review.html and session.tlog per mission; "
          f"`xdrone replay {out}/demo-episodic/session.tlog`)")
    return 0 if passed else 1
