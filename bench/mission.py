"""Benchmark: a mission's speed at --speedup max against the whole vehicle's, and where a decision's wall time goes.

Run: .venv/bin/python bench/mission.py [--file mission_files/demo-episodic.toml] [--seed N] [--no-estimates]
                                      [--repeat 5] [--paired] [--vehicle-rounds 6] [--cprofile 25]

The vehicle and the ground station run as the mission runs them (`xdrone vehicle --lockstep`, `xdrone station`,
child processes over UDP on 127.0.0.1, the mission's own arguments); the pilot is `xdrone fly` with the mission's
arguments, run in this process so that its parts can be timed. The pilot starts once the station has heard the
vehicle: the station's start-up (about a second of CPU) would otherwise land in the first decisions of a search a
second long and move its figures by a third from run to run (`--station-alongside` starts them together, as
`xdrone mission` does). The search is measured from its first decision to
its last: decisions per wall second and simulated seconds per wall second. Beside it, the whole vehicle's
real-time factor (bench/vehicle.py's measurement: 1 m GUIDED moves with the MAVLink endpoint streaming) measured
in the same run, before and after each mission, the ratio of the two (target >= 0.5), and the CPU milliseconds per
decision of the pilot, the vehicle and the station (less sensitive than wall time to a busy machine). `--paired`
flies each repeat without and then with the estimates: the difference of their milliseconds a decision is what the
estimate, computed while the move flies, still adds to a decision's wall time.

The breakdown times the pilot's parts by wrapping them (a few microseconds each): the clock grants by kind
(the move's grant, the snapshots, the fixed steps of the climb and the landing), within the move's grant the
vehicle's own simulation of it (its simulated seconds at the vehicle's measured real-time factor) and the rest
(round trips and waits), the decision's estimate, the policy's Q-values, the publication of the decision. Prints
figures; not a pass/fail test.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import xdrone.cli  # noqa: E402,F401  (first: it sets the pilot's BLAS threads before numpy loads)

from bench.vehicle import Telemetry, airborne, timed_moves  # noqa: E402

DEFAULT_FILE = Path(__file__).resolve().parents[1] / "mission_files" / "demo-episodic.toml"
MOVE_GRANT = "grant: the move (fly_to), less the estimate"
"""The move's grant, without the decision's estimate computed inside it (`LockstepClient.during_move`)."""


def vehicle_rtf(rounds: int, moves: int = 8, per_move: float = 2.0) -> float:
    """The whole vehicle's real-time factor on the wall clock (bench/vehicle.py: moves with telemetry streaming)."""
    v = airborne()
    tel = Telemetry(v)
    try:
        sim = wall = 0.0
        for _ in range(rounds):
            s, w, _ = timed_moves(v, moves, per_move, tel)
            sim, wall = sim + s, wall + w
    finally:
        tel.close()
    return sim / wall


class Timings:
    """Wall seconds and calls of the wrapped parts, and the step times seen by the pilot's on_step."""

    def __init__(self) -> None:
        self.spent: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self.move_sim_s = 0.0
        self.step_wall: list[float] = []
        self.step_sim: list[float] = []
        self.step_cpu: list[dict[str, float]] = []
        self.profile: cProfile.Profile | None = None
        self.pids: dict[str, int] = {}
        """The vehicle's and the station's process ids: their CPU time is read at each step."""
        self._undo: list = []

    def cpu(self) -> dict[str, float]:
        """CPU seconds so far of the pilot (this process) and of each child (Linux /proc)."""
        out = {"pilot": time.process_time()}
        for name, pid in self.pids.items():
            try:
                with open(f"/proc/{pid}/stat") as f:
                    fields = f.read().rpartition(")")[2].split()
                out[name] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
            except (OSError, ValueError, IndexError):
                out[name] = float("nan")
        return out

    def add(self, part: str, seconds: float) -> None:
        """Count `seconds` of wall time to `part`."""
        self.spent[part] = self.spent.get(part, 0.0) + seconds
        self.calls[part] = self.calls.get(part, 0) + 1

    def wrap(self, owner, name: str, part: str | None = None, classify=None) -> None:
        """Time every call of owner.name (a class's method or a module's function) as `part`."""
        fn = getattr(owner, name)
        timings = self

        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                timings.add(classify(*a, **k) if classify else part, time.perf_counter() - t0)

        setattr(owner, name, wrapper)
        self._undo.append((owner, name, fn))

    def undo(self) -> None:
        """Put the wrapped functions back."""
        for owner, name, fn in reversed(self._undo):
            setattr(owner, name, fn)
        self._undo.clear()


def instrument(t: Timings) -> None:
    """Wrap the pilot's parts (a decision's estimate, Q-values, publication, the grants by kind)."""
    import learner.flight.pilot as pilot
    from learner.flight.outbox import DecisionOutbox
    from learner.flight.world import FlightWorld
    from mavclient.lockstep_client import LockstepClient
    from mavclient.vehicle_link import VehicleLink

    t.wrap(FlightWorld, "estimates", "estimate (FlightWorld.estimates, while the move flies)")
    t.wrap(FlightWorld, "extension", "estimate's companion (FlightWorld.extension)")
    t.wrap(pilot, "q_values", "policy Q-values")
    t.wrap(DecisionOutbox, "send", "publish decision (outbox.send)")
    t.wrap(DecisionOutbox, "settle", "outbox.settle")
    t.wrap(pilot.MailboxSearchEnv, "step", "env.step (the move, all of it)")
    t.wrap(VehicleLink, "check_guided", "check_guided")
    fly_to = LockstepClient.fly_to

    def timed_fly_to(self, *a, **k):
        start, work = self.clock_ms, self.work_s
        t0 = time.perf_counter()
        try:
            return fly_to(self, *a, **k)
        finally:
            # the decision's estimate runs inside the move's grant (LockstepClient.during_move): counted apart
            t.add(MOVE_GRANT, time.perf_counter() - t0 - (self.work_s - work))
            t.move_sim_s += (self.clock_ms - start) / 1000.0

    LockstepClient.fly_to = timed_fly_to
    t._undo.append((LockstepClient, "fly_to", fly_to))
    t.wrap(LockstepClient, "sync", "grant: snapshot (sync)")
    t.wrap(LockstepClient, "advance", "grant: fixed step (advance)")


def fly_pilot(args: argparse.Namespace, pilot_argv: list[str], t: Timings) -> int:
    """`xdrone fly` with the mission's arguments, in this process, recording each step's wall and simulated time."""
    import learner.flight.pilot as pilot
    from xdrone.cli import build_parser

    real_fly = pilot.fly

    def fly(*a, **k):
        shown = k.get("on_step")

        def on_step(rec):
            t.step_wall.append(time.perf_counter())
            t.step_sim.append(rec.time_s)
            t.step_cpu.append(t.cpu())
            if t.profile is not None and len(t.step_wall) == 1:
                t.profile.enable()  # the search only, not the start-up
            if shown is not None and args.verbose:
                shown(rec)
        k["on_step"] = on_step
        return real_fly(*a, **k)

    pilot.fly = fly
    try:
        parsed = build_parser(pilot_argv).parse_args(pilot_argv)
        return parsed._run(parsed)
    finally:
        pilot.fly = real_fly


def run_mission(args: argparse.Namespace, t: Timings, out: Path) -> tuple[int, float]:
    """Vehicle and station as the mission starts them, the pilot here; (pilot's exit code, wall seconds)."""
    from xdrone.scenario.file import LINK_NAMES, load_scenario
    from xdrone.scenario.launcher import READY_TIMEOUT_S, pilot_args, vehicle_args
    from xdrone.scenario.processes import Child, free_udp_ports, stop_all

    s = load_scenario(args.file)
    s.mission.speedup = "max"
    if args.seed is not None:
        s.mission.seed = args.seed
    ports = dict(zip(LINK_NAMES, free_udp_ports(len(LINK_NAMES))))
    links = [f"udpin:127.0.0.1:{p}" for p in ports.values()]
    children = []
    try:
        vehicle = Child("vehicle", vehicle_args(s, links), out / "vehicle.log", ready_marker="ready")
        children.append(vehicle)
        vehicle.wait_ready(READY_TIMEOUT_S)
        t.pids["vehicle"] = vehicle.proc.pid
        children.append(Child("station", ["station", "--connect", f"udpout:127.0.0.1:{ports['station']}",
                                          "--tlog", str(out / "session.tlog"), "--size", f"{s.world.size:g}",
                                          "--sysid", str(s.station.sysid), "--no-console"], out / "station.log"))
        t.pids["station"] = children[-1].proc.pid
        if not args.station_alongside:
            wait_for_line(out / "station.log", "heartbeat from the vehicle", READY_TIMEOUT_S)
        argv = pilot_args(s, f"udpout:127.0.0.1:{ports['pilot']}", out / "flight.json")
        if args.no_estimates:
            argv.append("--no-estimates")
        t0 = time.perf_counter()
        code = fly_pilot(args, argv, t)
        return code, time.perf_counter() - t0
    finally:
        stop_all(children)


def wait_for_line(log: Path, text: str, timeout_s: float) -> None:
    """Wait until a child's log holds `text` (the station's start-up, about a second of CPU, then stays out of the
    search's figures)."""
    deadline = time.monotonic() + timeout_s
    while not (log.exists() and text in log.read_text(errors="replace")):
        if time.monotonic() > deadline:
            raise SystemExit(f"no '{text}' in {log} within {timeout_s:g} s")
        time.sleep(0.05)


def figures(t: Timings, rtf: float) -> dict[str, float]:
    """The search's figures: decisions and simulated seconds per wall second, and the ratio to the vehicle's RTF."""
    wall = t.step_wall[-1] - t.step_wall[0]
    sim = t.step_sim[-1] - t.step_sim[0]
    decisions = len(t.step_wall) - 1
    cpu = {name: (t.step_cpu[-1][name] - t.step_cpu[0][name]) * 1000.0 / decisions for name in t.step_cpu[0]}
    return {"wall": wall, "sim": sim, "decisions": decisions, "per_s": decisions / wall, "rtf": sim / wall,
            "vehicle": rtf, "ratio": sim / wall / rtf, "cpu": cpu}


def report(t: Timings, f: dict[str, float], wall_s: float) -> None:
    """Print the figures and the breakdown of one run."""
    print(f"pilot process, connect to land     : {wall_s:7.1f} wall s, {f['decisions'] + 1} decisions")
    print(f"search, first step to last         : {f['wall']:7.2f} wall s, {f['sim']:.1f} simulated s, "
          f"{f['decisions']} decisions")
    print(f"decisions per wall second          : {f['per_s']:7.1f}   ({1000 / f['per_s']:.1f} ms a decision)")
    print(f"simulated s per wall s (mission)   : {f['rtf']:7.1f} x real time")
    print(f"whole vehicle, same run            : {f['vehicle']:7.1f} x real time   (bench/vehicle.py's measurement, "
          "mean of before and after the mission)")
    print(f"ratio mission / vehicle            : {f['ratio']:7.2f}   (target >= 0.5)")
    print("CPU ms per decision (the search)   : " + ", ".join(f"{k} {v:.1f}" for k, v in f["cpu"].items())
          + "   (ticks of 10 ms: whole flights only)")
    steps = t.calls.get("env.step (the move, all of it)", 0)
    per = 1000.0 / max(1, steps)
    print(f"where a decision's wall time goes (ms per decision, over {steps} decisions, the whole flight):")
    for part, s in sorted(t.spent.items(), key=lambda kv: -kv[1]):
        print(f"  {part:46s}: {s * per:7.2f}   ({t.calls[part]} calls)")
    moves = t.calls.get(MOVE_GRANT, 0)
    if moves:
        simulate = t.move_sim_s / f["vehicle"]
        grant = t.spent[MOVE_GRANT]
        print(f"  the move's grant, split ({moves} grants, {t.move_sim_s / moves:.2f} simulated s each):")
        print(f"    {'the vehicle simulating it (at its RTF)':44s}: {simulate * 1000 / moves:7.2f} ms a grant")
        print(f"    {'round trips, waits, snapshot':44s}: {(grant - simulate) * 1000 / moves:7.2f} ms a grant")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--file", type=Path, default=DEFAULT_FILE, help="mission file (default: the demo's episodic)")
    ap.add_argument("--seed", type=int, default=None, help="the pilot's seed (default: the mission's)")
    ap.add_argument("--no-estimates", action="store_true", help="fly without the decisions' carried estimates")
    ap.add_argument("--vehicle-rounds", type=int, default=6,
                    help="rounds of 8 moves for the vehicle's RTF, measured before and after each mission")
    ap.add_argument("--cprofile", type=int, default=0, metavar="N",
                    help="also profile the pilot's search with cProfile and print its N costliest functions (slows it)")
    ap.add_argument("--verbose", action="store_true", help="print each step as `xdrone fly` does")
    ap.add_argument("--out", type=Path, default=None, help="folder for the logs (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="fly the mission this many times and print the medians (a shared machine moves one run a lot)")
    ap.add_argument("--station-alongside", action="store_true",
                    help="start the pilot with the station, as `xdrone mission` does, instead of once the station has "
                         "heard the vehicle (its start-up then lands in the first decisions)")
    ap.add_argument("--paired", action="store_true",
                    help="fly each repeat twice, without and with the estimates, and print what the estimate adds to a "
                         "decision's wall time (the difference of each pair)")
    args = ap.parse_args(argv)

    runs = []
    added: list[float] = []
    code = 0
    total = args.repeat * (2 if args.paired else 1)
    for k in range(total):
        if args.paired:
            args.no_estimates = k % 2 == 0
        before = vehicle_rtf(args.vehicle_rounds)
        t = Timings()
        instrument(t)
        out = args.out or Path(tempfile.mkdtemp(prefix="bench-mission-"))
        prof = t.profile = cProfile.Profile() if args.cprofile else None
        try:
            code, wall_s = run_mission(args, t, out)
        finally:
            if prof:
                prof.disable()
            t.undo()
        after = vehicle_rtf(args.vehicle_rounds)
        if code != 0 or len(t.step_wall) < 3:
            print(f"the pilot exited with {code} after {len(t.step_wall)} steps (logs in {out})")
            return 1
        runs.append(figures(t, (before + after) / 2))
        if args.paired and not args.no_estimates:
            added.append(1000.0 / runs[-1]["per_s"] - 1000.0 / runs.pop(-2)["per_s"])
            print(f"pair {k // 2 + 1}/{args.repeat}: the estimate adds {added[-1]:.1f} ms to a decision's wall time")
        if args.repeat > 1 or args.paired:
            r = runs[-1]
            print(f"run {k + 1}/{total}"
                  f"{' (no estimates)' if args.no_estimates else ''}: {r['per_s']:.1f} decisions per wall s, "
                  f"mission {r['rtf']:.1f}x, "
                  f"vehicle {r['vehicle']:.1f}x, ratio {r['ratio']:.2f}; CPU ms a decision "
                  + ", ".join(f"{k} {v:.1f}" for k, v in r["cpu"].items()), flush=True)
        print(f"logs: {out}")
    report(t, runs[-1], wall_s)
    if prof:
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(args.cprofile)
        print(buf.getvalue())
    if args.repeat > 1:
        print(f"median of {args.repeat} runs (the breakdown above is the last run's):")
        for key, label in (("per_s", "decisions per wall second"), ("rtf", "simulated s per wall s (mission)"),
                           ("vehicle", "whole vehicle (x real time)"), ("ratio", "ratio mission / vehicle"),
                           ("cpu vehicle", "vehicle CPU ms a decision"), ("cpu station", "station CPU ms a decision"),
                           ("cpu pilot", "pilot CPU ms a decision")):
            values = sorted(r["cpu"][key[4:]] if key.startswith("cpu ") else r[key] for r in runs)
            print(f"  {label:33s}: {statistics.median(values):7.2f}   (range {values[0]:.2f}-{values[-1]:.2f})")
    if added:
        a = sorted(added)
        print(f"the estimate adds to a decision's wall time: {statistics.median(a):.1f} ms   (median of {len(a)} pairs, "
              f"range {a[0]:.1f}-{a[-1]:.1f})")
    return 0

if __name__ == "__main__":
    sys.exit(main())
