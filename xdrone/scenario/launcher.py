"""Running a scenario (`xdrone mission`): vehicle, ground station and pilot as separate processes over UDP on 127.0.0.1.

This is the hardware-in-the-loop arrangement: each piece talks MAVLink on its own vehicle link,
so any of them can be replaced by real equipment (a real autopilot on the pilot's and station's
links, QGroundControl or MAVProxy on `--link`).

With a [faults] table every one of those links goes through a fault-injecting relay
(`linkfaults`, run here as threads), and an onboard view on a link of its own records what
the vehicle executed. With a [signing] table every process and the launcher's own links sign.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from linkfaults.engine import Relay
from xdrone.scenario.file import LINK_NAMES, Scenario
from xdrone.scenario.memory import MemorySample, MemorySampler
from xdrone.scenario.monitor import Monitor
from xdrone.scenario.onboard import OnboardView
from xdrone.scenario.processes import Child, check_stopped, free_udp_ports, stop_all, stop_signals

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
    relays: dict[str, dict] = field(default_factory=dict)
    """Each faulted link's relay counts (empty without [faults])."""
    onboard: OnboardView | None = None
    """What the vehicle executed and routed (only with [faults]); closed, its records kept."""
    gps_dropout: dict | None = None
    """The injected GPS dropout's record (only with faults.gps_dropout)."""
    memory: list[MemorySample] = field(default_factory=list)
    """Resident memory of vehicle, station and pilot over time (only when asked for: memory_period_s)."""


def vehicle_args(s: Scenario, links: list[str]) -> list[str]:
    """`xdrone vehicle` arguments for a scenario."""
    args = ["vehicle", "--speedup", s.speedup_arg, "--respawn", "--lockstep",
            "--home", f"{s.home.lat},{s.home.lon},{s.home.alt}", "--square", f"{s.world.size:g}",
            "--mailbox-seed", str(s.world.mailbox_seed)]
    for link in links:
        args += ["--connect", link]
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
    return args + signing_args(s)


def signing_args(s: Scenario) -> list[str]:
    """`--signing PASSPHRASE` for a child process, only when the mission has a [signing] table."""
    return [] if s.passphrase is None else ["--signing", s.passphrase]


def quiet_s(s: Scenario) -> float | None:
    """How long a silent station means the last explanation is not coming (faulted links only)."""
    f = s.link_faults("station")
    return None if f is None else 1.0 + 4 * (f.latency_s + f.jitter_s)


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
    if s.run.step_budget:
        args += ["--step-budget", str(s.run.step_budget)]
    if not s.run.estimates:
        args.append("--no-estimates")
    return args + signing_args(s)


def wait_for_pilot(pilot: Child, others: list[Child], timeout_s: float) -> tuple[int | None, str]:
    """Wait (wall clock) for the pilot to end; stop early when another child dies. (code, failure)."""
    deadline = time.monotonic() + timeout_s
    while True:
        check_stopped()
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


def run_scenario(s: Scenario, out: Path, console: bool = False, extra_links: list[str] | None = None,
                 memory_period_s: float | None = None, show_texts: bool = False) -> ScenarioRun:
    """Start the three processes, fly the scenario, stop everything; return where the artefacts are.

    With `memory_period_s`, the resident memory of each process is sampled that often (wall clock).
    With `show_texts`, each decision's short explanation is printed as the station sends it.
    """
    with stop_signals():
        return _run(s, out, console, extra_links, memory_period_s, show_texts)


def print_text(text: str) -> None:
    """Print one explanation line at once (the monitor's thread calls it while the mission flies)."""
    print(f"  {text}", flush=True)


def _start_relays(s: Scenario, vehicle_ports: dict[str, int]) -> dict[str, Relay]:
    """One relay per link with the scenario's faults, listening on a port of the OS's choosing."""
    relays = {}
    for name in LINK_NAMES:
        relays[name] = Relay(("127.0.0.1", 0), ("127.0.0.1", vehicle_ports[name]), s.link_faults(name),
                             name=f"relay-{name}").start()
    return relays


def _run(s: Scenario, out: Path, console: bool, extra_links: list[str] | None,
         memory_period_s: float | None = None, show_texts: bool = False) -> ScenarioRun:
    out.mkdir(parents=True, exist_ok=True)
    faulted = s.faults is not None
    ports = free_udp_ports(len(LINK_NAMES) + (1 if faulted else 0))
    vehicle_ports = dict(zip(LINK_NAMES, ports))
    links = [f"udpin:127.0.0.1:{p}" for p in ports] + list(extra_links or [])
    tlog, flight_log = out / "session.tlog", out / "flight.json"
    t0 = time.monotonic()
    children: list[Child] = []
    monitor = onboard = memory = None
    relays: dict[str, Relay] = {}
    run = None
    try:
        vehicle = Child("vehicle", vehicle_args(s, links), out / "vehicle.log", ready_marker="ready")
        children.append(vehicle)
        vehicle.wait_ready(READY_TIMEOUT_S)
        client_ports = dict(vehicle_ports)
        if faulted:
            onboard = OnboardView(f"udpout:127.0.0.1:{ports[-1]}", s.passphrase)
            relays = _start_relays(s, vehicle_ports)
            client_ports = {name: r.port for name, r in relays.items()}
        station_cmd = ["station", "--connect", f"udpout:127.0.0.1:{client_ports['station']}", "--tlog", str(tlog),
                       "--size", f"{s.world.size:g}", "--sysid", str(s.station.sysid), *signing_args(s)]
        station = Child("station", station_cmd + ([] if console else ["--no-console"]), out / "station.log",
                        passthrough=console)
        children.append(station)
        monitor = Monitor(f"udpout:127.0.0.1:{client_ports['monitor']}", s.station.sysid, s.passphrase, s.gps_dropout,
                          show=print_text if show_texts else None)
        pilot = Child("pilot", pilot_args(s, f"udpout:127.0.0.1:{client_ports['pilot']}", flight_log), out / "pilot.log")
        children.append(pilot)
        if memory_period_s:
            mon = monitor
            memory = MemorySampler(lambda: {c.name: c.proc.pid for c in children if c.proc.poll() is None},
                                   lambda: mon.decision_time_s, memory_period_s)
        remaining = s.mission.timeout_s - (time.monotonic() - t0)
        code, failure = wait_for_pilot(pilot, [vehicle, station], max(remaining, 1.0))
        error = "" if code == 0 or failure else (pilot.last_error or "")
        if code is None and not failure:
            error = f"the pilot did not finish within mission.timeout_s = {s.mission.timeout_s:g} s"
        if flight_log.exists() and not failure:
            steps = len(json.loads(flight_log.read_text())["steps"])
            if steps:
                # The station explains each decision as it arrives; wait for the last one before stopping it
                # (on a lossy link it may never come: then until the station has been quiet a while).
                monitor.wait_for_step(steps - 1, timeout=10.0, quiet_s=quiet_s(s))
        run = ScenarioRun(out, tlog, flight_log, code, error, time.monotonic() - t0, list(monitor.station_texts),
                          {"pilot": vehicle_ports["pilot"], "station": vehicle_ports["station"],
                           "monitor": vehicle_ports["monitor"]}, failure)
        return run
    finally:
        samples = memory.close() if memory is not None else []
        stop_all(children)
        stats = {name: r.stop() for name, r in relays.items()}
        if onboard is not None:
            onboard.close()
        if monitor is not None:
            monitor.close()
        if run is not None:
            run.relays, run.onboard, run.memory = stats, onboard, samples
            if monitor.dropout is not None:
                run.gps_dropout = monitor.dropout.finish().as_dict()
