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


def fly_held_log(model_dir: Path, task: str, mode: str, steps: int, start_cell: tuple[int, int], *vehicle_options: str):
    """The pilot flies the trained agent in `model_dir` for `steps` decisions, with the carried estimates, through a
    held vehicle started with `vehicle_options`; returns its flight log."""
    from flightsim.world import WorldConfig
    from learner.estimates.decision_estimates import EstimateSource
    from learner.flight.backend import FlightSettings
    from learner.dqn.model_io import load_agent
    from learner.flight.pilot import FlightGoal, fly
    from xdrone.scenario.processes import free_udp_port

    agent = load_agent(model_dir)
    port = free_udp_port()
    proc = start_held_vehicle(port, *vehicle_options)
    try:
        source = EstimateSource.for_model(agent.model, model_dir, mode, WorldConfig(respawn=task == "non-episodic"))
        return fly(agent.model, f"udpout:127.0.0.1:{port}", task, mode, FlightGoal(steps=steps, land=False),
                   FlightSettings(start_cell=start_cell), estimates=source)
    finally:
        end_process(proc, 10)


def fly_held(model_dir: Path, task: str, mode: str, steps: int, start_cell: tuple[int, int], *vehicle_options: str):
    """`fly_held_log`'s decisions, as the pilot sent them."""
    log = fly_held_log(model_dir, task, mode, steps, start_cell, *vehicle_options)
    return [rec.decision for rec in log.steps]
