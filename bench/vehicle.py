"""Benchmark: real-time factor of the whole vehicle vs a bare JSBSim F450 loop, and the 1 m move.

Run: .venv/bin/python bench/vehicle.py [--rounds 25] [--moves 8] [--repeat 5] [--no-mavlink] [--control-rate HZ]

The whole vehicle is JSBSim at 240 Hz + sensors + estimator + controller + modes, flying 1 m
GUIDED moves at the default (maximum) speed, at `--speedup max`, stepped as the runner steps it
(one control period, then the endpoint); with the MAVLink endpoint streaming its default
telemetry to a UDP client, which reads in a thread of its own as a ground station would in its own
process (reading in the vehicle's thread would cost about 0.01 of the ratio). The bare loop is the same F450 model with only `run()` calls. The two
are measured in alternating rounds of the same run, so a busy machine slows both alike; the
ratio is given on the wall clock and on this thread's CPU time (the fairer one when other
processes share the cores: it leaves out the time the scheduler gave them). Prints figures; not
a pass/fail test. Targets: whole vehicle >= 100x real time and >= 0.7 of the
bare loop; a 1 m move settles within 0.1 m in <= 1.5 s with <= 0.1 m overshoot.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from autopilot.modes import GUIDED  # noqa: E402
from autopilot.vehicle import Vehicle, VehicleConfig  # noqa: E402
from flightsim.f450 import F450  # noqa: E402

MOVES = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)]


def airborne(alt: float = 5.0, config: VehicleConfig | None = None) -> Vehicle:
    """A vehicle hovering in GUIDED at (5.5, 5.5, -alt)."""
    v = Vehicle(config)
    v.run_for(2.5)
    assert v.set_mode(GUIDED).ok and v.arm().ok and v.takeoff(alt).ok
    v.run_for(6.0)
    assert v.set_position_target_local(5.5, 5.5, -alt).ok
    v.run_for(8.0)
    return v


class Telemetry:
    """The MAVLink endpoint on a udpin link with one client that has said hello (so it gets streams)."""

    def __init__(self, vehicle: Vehicle) -> None:
        from autopilot.mavlink.endpoint import Endpoint
        from autopilot.mavlink.links import open_link
        from pymavlink import mavutil

        os.environ["MAVLINK20"] = "1"
        self.link = open_link("udpin:127.0.0.1:0")
        port = self.link.sock.getsockname()[1]
        self.endpoint = Endpoint(vehicle, [self.link])
        self.client = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                                 source_component=190, dialect="ardupilotmega")
        self.client.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self.received = 0
        self.endpoint.service()
        # the ground station reads in a thread of its own (a real one is another process): this thread's CPU
        # time, the one the ratio is taken on, is the vehicle's alone
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        """Read what the client gets, like a ground station, until closed."""
        sock = self.client.port
        sock.settimeout(0.05)
        while not self._stop.is_set():
            try:
                data = sock.recv(65535)
            except (TimeoutError, BlockingIOError, socket.timeout):
                continue
            except OSError:
                return
            self.received += 1 if data else 0

    def close(self) -> None:
        self._stop.set()
        self._reader.join(timeout=1.0)
        self.endpoint.close()
        self.client.close()


def run_vehicle(v: Vehicle, seconds: float, tel: Telemetry | None) -> None:
    """Advance like the runner at --speedup max: physics a control period at a time, endpoint serviced between."""
    if tel is None:
        v.run_for(seconds)
        return
    ep = tel.endpoint
    period = v.ctrl_dt
    n = int(round(seconds / period))
    for i in range(n):
        v.run_for(period)
        ep.service()
        if i % 30 == 0:
            v.gcs_heartbeat()


def timed_moves(v: Vehicle, moves: int, per_move: float, tel: Telemetry | None) -> tuple[float, float, float]:
    """Fly `moves` 1 m moves; returns (simulated seconds, wall seconds, CPU seconds)."""
    sim0, t0, c0 = v.time_s, time.perf_counter(), time.thread_time()
    for i in range(moves):
        dn, de = MOVES[i % 4]
        sp = v.sp
        v.set_position_target_local(sp.north + dn, sp.east + de, sp.down)
        run_vehicle(v, per_move, tel)
    return v.time_s - sim0, time.perf_counter() - t0, time.thread_time() - c0


def bare_loop(m: F450, seconds: float) -> tuple[float, float, float]:
    """The reference: only run() calls; returns (simulated seconds, wall seconds, CPU seconds)."""
    run = m.run
    n = int(round(seconds * m.config.rate_hz))
    t0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(n):
        run()
    return n * m.dt, time.perf_counter() - t0, time.thread_time() - c0


def measure_move(v: Vehicle, dn: float, de: float, seconds: float = 3.0) -> tuple[float, float]:
    """Settle time (to 0.1 m, true position) and overshoot of one move, sampled at the control rate."""
    sp = v.sp
    n0, e0 = sp.north, sp.east
    tn, te = n0 + dn, e0 + de
    v.set_position_target_local(tn, te, sp.down)
    t0, settle, over = v.time_s, 0.0, 0.0
    while v.time_s - t0 < seconds:
        v.run_for(v.ctrl_dt)
        n, e, _ = v.true_position_ned()
        if math.hypot(tn - n, te - e) > 0.1:
            settle = v.time_s - t0
        over = max(over, (n - n0) * dn + (e - e0) * de - 1.0)
    return settle, over


PARTS = (("IMU read and output predictor", "sim", "read_imu"), ("IMU read and output predictor", "estimator", "predict_imu"),
         ("GPS and fusion", "sim", "sample_gps"), ("GPS and fusion", "estimator", "update_gps"),
         ("GPS and fusion", "estimator", "update_baro"), ("10 Hz checks", "loop", "_slow_step"),
         ("controller", "controller", "update"), ("actuate", "sim", "actuate"))
"""(part, owner, method) timed by `parts`: the methods the flight loop's control step calls, as wrapped there."""


def parts(v: Vehicle, tel: Telemetry | None, moves: int, per_move: float) -> dict[str, float]:
    """Microseconds per control period of each part of the step, by wrapping the methods the loop calls.

    Each wrapper adds about 0.2 us of its own (two perf_counter_ns calls); the mode's update is what is left.
    """
    owners = {"sim": v.sim, "estimator": v.estimator, "loop": v.loop, "controller": v.controller}
    spent: dict[str, int] = {}

    def timed(part: str, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter_ns()
            try:
                return fn(*a, **k)
            finally:
                spent[part] = spent.get(part, 0) + time.perf_counter_ns() - t0
        return wrapper

    for part, owner, name in PARTS:
        setattr(owners[owner], name, timed(part, getattr(owners[owner], name)))
    if tel is not None:
        tel.endpoint.service = timed("endpoint service()", tel.endpoint.service)
    periods = int(round(moves * per_move / v.ctrl_dt))
    timed_moves(v, moves, per_move, tel)
    for _, owner, name in PARTS:
        delattr(owners[owner], name)  # the class's methods again
    if tel is not None:
        del tel.endpoint.service
    return {part: us / periods / 1000.0 for part, us in spent.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=25, help="alternating bare/vehicle rounds per measurement")
    ap.add_argument("--moves", type=int, default=8, help="1 m moves per vehicle round")
    ap.add_argument("--per-move", type=float, default=2.0, help="simulated seconds per move")
    ap.add_argument("--no-mavlink", action="store_true", help="leave the MAVLink endpoint out")
    ap.add_argument("--repeat", type=int, default=5,
                    help="measure this many times over (one vehicle) and print the median and range of the CPU ratio; "
                         "one measurement moves by +-0.04 on a shared machine")
    ap.add_argument("--parts", action="store_true",
                    help="also time each part of the control step (microseconds per control period)")
    ap.add_argument("--control-rate", type=float, default=None,
                    help="VehicleConfig.control_rate_hz (default: the vehicle's own)")
    args = ap.parse_args(argv)

    config = None if args.control_rate is None else VehicleConfig(control_rate_hz=args.control_rate)
    bare = F450()
    bare.set_sticks(0.0, 0.0, 0.0, 0.415)
    cpu_ratios = []
    v = tel = None
    for k in range(args.repeat):
        # a fresh vehicle for every measurement: one flown for all of them runs its battery down into the
        # failsafe (RTL, then landed: the moves are no longer flown)
        if tel is not None:
            tel.close()
        v, tel = airborne(config=config), None
        if not args.no_mavlink:
            try:
                tel = Telemetry(v)
            except ImportError as exc:
                print(f"(MAVLink endpoint not available: {exc}; measuring without telemetry)")
        vs = vw = vc = bs = bw = bc = 0.0
        for _ in range(args.rounds):
            s, w, c = bare_loop(bare, args.moves * args.per_move)
            bs, bw, bc = bs + s, bw + w, bc + c
            s, w, c = timed_moves(v, args.moves, args.per_move, tel)
            vs, vw, vc = vs + s, vw + w, vc + c
        cpu_ratios.append((vs / vc) / (bs / bc))
        if args.repeat > 1:
            print(f"measurement {k + 1}/{args.repeat}: ratio on CPU time {cpu_ratios[-1]:.2f}", flush=True)
    rtf_bare, rtf_vehicle = bs / bw, vs / vw
    settles, overs = [], []
    for dn, de in MOVES * 2:
        s, o = measure_move(v, dn, de)
        settles.append(s)
        overs.append(o)
    what = "whole vehicle + MAVLink telemetry" if tel else "whole vehicle (no MAVLink)"
    last = " (last measurement)" if args.repeat > 1 else ""
    print(f"bare JSBSim F450 loop (run() only) : {rtf_bare:7.0f} x real time{last}")
    print(f"{what:35s}: {rtf_vehicle:7.0f} x real time   (target >= 100; control {1 / v.ctrl_dt:.0f} Hz){last}")
    print(f"ratio vehicle / bare, wall clock   : {rtf_vehicle / rtf_bare:7.2f}{last}")
    ranked = sorted(cpu_ratios)
    print(f"ratio on CPU time                  : {statistics.median(ranked):7.2f}       (target >= 0.7; median of "
          f"{args.repeat}, range {ranked[0]:.2f}-{ranked[-1]:.2f}, {sum(r >= 0.7 for r in ranked)} of {args.repeat} "
          f">= 0.7)")
    print(f"1 m move settle to 0.1 m           : mean {statistics.mean(settles):.2f} s, "
          f"worst {max(settles):.2f} s   (target <= 1.5 s)")
    print(f"1 m move overshoot                 : mean {statistics.mean(overs):.3f} m, "
          f"worst {max(overs):.3f} m   (target <= 0.1 m)")
    if args.parts:
        us = parts(v, tel, args.moves * args.rounds, args.per_move)
        print(f"per control period ({1 / v.ctrl_dt:.0f} Hz), microseconds of Python:")
        for part, t in sorted(us.items(), key=lambda kv: -kv[1]):
            print(f"  {part:33s}: {t:6.1f}")
        print(f"  {'sum':33s}: {sum(us.values()):6.1f}")
    if tel:
        print(f"telemetry datagrams received       : {tel.received}")
        tel.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
