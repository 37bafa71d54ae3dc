"""For the lockstep tests: a vehicle process held from boot until the pilot's first grant."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from xdrone.scenario.processes import end_process

ROOT = Path(__file__).resolve().parents[1]
HELD_VEHICLE = [sys.executable, "-m", "xdrone.cli", "vehicle", "--lockstep"]
"""`xdrone vehicle` with the runner's boot hold."""


def start_held_vehicle(port: int, *options: str) -> subprocess.Popen:
    """The vehicle on udpin:127.0.0.1:`port` at --speedup max, ready; end it with end_process(proc)."""
    proc = subprocess.Popen([*HELD_VEHICLE, "--link", f"udpin:127.0.0.1:{port}", "--speedup", "max", *options],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = proc.stdout.readline()  # the ready line, or '' if it died (bounded by its own start-up)
    if "ready" not in line:
        end_process(proc, 5)
        raise AssertionError(f"the vehicle did not start: {line}{proc.stdout.read()[-2000:]}")
    return proc
