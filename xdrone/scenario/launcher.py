"""Running a scenario (`xdrone mission`): vehicle, ground station and pilot as separate processes over UDP on 127.0.0.1.

This is the hardware-in-the-loop arrangement: each piece talks MAVLink on its own vehicle link,
so any of them can be replaced by real equipment (a real autopilot on the pilot's and station's
links, QGroundControl or MAVProxy on `--link`).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from protocol.errors import XdroneError
from xdrone.scenario.file import Scenario
from xdrone.scenario.monitor import Monitor
from xdrone.scenario.processes import Child, free_udp_ports, stop_all, stop_signals

READY_TIMEOUT_S = 60.0
"""Wall-clock seconds for the vehicle to load JSBSim and open its links."""


@dataclass
class ScenarioRun:
    """Where a run's artefacts are and how its processes ended."""

    out: Path
    tlog: Path
    flight_log: Path
    pilot_code: int | None
    pilot_error: str = ""
    wall_time_s: float = 0.0
    monitor_texts: list[str] = field(default_factory=list)
    ports: dict[str, int] = field(default_factory=dict)
    child_failure: str = ""
    """Set when the vehicle or the station died before the pilot finished: which, how, and its log."""


def vehicle_args(s: Scenario, links: list[str]) -> list[str]:
    """`xdrone vehicle` arguments for a scenario."""
    args = ["vehicle", "--speedup", s.speedup_arg, "--respawn",
            "--home", f"{s.home.lat},{s.home.lon},{s.home.alt}", "--square", f"{s.world.size:g}",
            "--mailbox-seed", str(s.world.mailbox_seed)]
    for link in links:
        args += ["--link", link]
    if s.params_path is not None:
        args += ["--params", str(s.params_path)]
    if s.mailbox_list():
        args += ["--mailboxes", ";".join(f"{n:g},{e:g}" for n, e in s.mailbox_list())]
    for name, flag in (("gps_noise", "--gps-noise"), ("baro_noise", "--baro-noise"), ("range_noise", "--range-noise"),
                       ("seed", "--sensor-seed")):
        v = getattr(s.sensors, name)
        if v is not None:
            args += [flag, f"{v:g}"]
    if s.wind.speed or s.wind.gust:
        args += ["--wind-speed", f"{s.wind.speed:g}", "--wind-dir", f"{s.wind.direction:g}", "--wind-gust", f"{s.wind.gust:g}"]
    return args


def pilot_args(s: Scenario, connect: str, flight_log: Path) -> list[str]:
    """`xdrone fly` arguments for a scenario."""
    args = ["fly", "--model", str(s.model_path), "--connect", connect, "--task", s.mission.task,
            "--altitude", f"{s.flight.altitude:g}", "--tolerance", f"{s.flight.tolerance:g}",
            "--settle", f"{s.flight.settle:g}", "--move-timeout", f"{s.flight.move_timeout:g}",
            "--seed", str(s.mission.seed), "--log", str(flight_log), "--episodes", str(s.run.episodes)]
    if s.start_cell() is not None:
        args += ["--start", "{},{}".format(*s.start_cell())]
    if s.run.steps is not None:
        args += ["--steps", str(s.run.steps)]
    if s.run.finds is not None:
        args += ["--finds", str(s.run.finds)]
    return args


def wait_for_pilot(pilot: Child, others: list[Child], timeout_s: float) -> tuple[int | None, str]:
    """Wait (wall clock) for the pilot to end; stop early when another child dies. (code, failure)."""
    deadline = time.monotonic() + timeout_s
    while True:
        code = pilot.wait(0.1)
        if code is not None:
            return code, ""
        for child in others:
            rc = child.proc.poll()
            if rc is not None:
                return None, (f"the {child.name} exited with code {rc} during the mission: "
                              f"{child.last_error or 'no message'} (see {child.log_path})")
        if time.monotonic() > deadline:
            return None, ""


def run_scenario(s: Scenario, out: Path, console: bool = False, extra_links: list[str] | None = None) -> ScenarioRun:
    """Start the three processes, fly the scenario, stop everything; return where the artefacts are."""
    with stop_signals():
        return _run(s, out, console, extra_links)


def _run(s: Scenario, out: Path, console: bool, extra_links: list[str] | None) -> ScenarioRun:
    out.mkdir(parents=True, exist_ok=True)
    pilot_port, station_port, monitor_port = free_udp_ports(3)
    links = [f"udpin:127.0.0.1:{p}" for p in (pilot_port, station_port, monitor_port)] + list(extra_links or [])
    tlog, flight_log = out / "session.tlog", out / "flight.json"
    t0 = time.monotonic()
    children: list[Child] = []
    monitor = None
    try:
        vehicle = Child("vehicle", vehicle_args(s, links), out / "vehicle.log", ready_marker="ready")
        children.append(vehicle)
        vehicle.wait_ready(READY_TIMEOUT_S)
        station_cmd = ["station", "--connect", f"udpout:127.0.0.1:{station_port}", "--tlog", str(tlog),
                       "--size", f"{s.world.size:g}", "--sysid", str(s.station.sysid)]
        station = Child("station", station_cmd + ([] if console else ["--no-console"]), out / "station.log",
                        passthrough=console)
        children.append(station)
        monitor = Monitor(f"udpout:127.0.0.1:{monitor_port}", s.station.sysid)
        pilot = Child("pilot", pilot_args(s, f"udpout:127.0.0.1:{pilot_port}", flight_log), out / "pilot.log")
        children.append(pilot)
        remaining = s.mission.timeout_s - (time.monotonic() - t0)
        code, failure = wait_for_pilot(pilot, [vehicle, station], max(remaining, 1.0))
        error = "" if code == 0 or failure else (pilot.last_error or "")
        if code is None and not failure:
            error = f"the pilot did not finish within mission.timeout_s = {s.mission.timeout_s:g} s"
        if flight_log.exists() and not failure:
            steps = len(json.loads(flight_log.read_text())["steps"])
            if steps:
                # The station explains each decision as it arrives; wait for the last one before stopping it.
                monitor.wait_for_step(steps - 1, timeout=10.0)
        return ScenarioRun(out, tlog, flight_log, code, error, time.monotonic() - t0, list(monitor.station_texts),
                          {"pilot": pilot_port, "station": station_port, "monitor": monitor_port}, failure)
    finally:
        stop_all(children)
        if monitor is not None:
            monitor.close()
