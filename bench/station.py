"""Benchmark of the ground station: decision -> STATUSTEXT latency, replay throughput, mission wall time.

Run from the repository root:  .venv/bin/python bench/station.py [--decisions N] [--log-decisions N]
Prints figures only (no pass/fail). Targets: latency median < 5 ms; replay >= 0.5 x pymavlink's plain parse.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "tests"))  # the synthetic decisions are a test helper, not product code

from introspection.replay import replay_log  # noqa: E402
from protocol.mavlink import PILOT_COMPID, PILOT_SYSID, connect, mavutil, send_heartbeat  # noqa: E402
from synthetic import decisions, write_log  # noqa: E402
from xdrone.scenario.processes import end_process, free_udp_port  # noqa: E402


def percentile(values: list[float], q: float) -> float:
    """The q-th percentile (nearest rank)."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, int(round(q / 100 * len(ordered) + 0.5)) - 1))]


def bench_latency(n: int, workdir: Path) -> dict[str, float]:
    """Median and p99 (ms) from a decision leaving the sender to its short STATUSTEXT arriving back."""
    port = free_udp_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "xdrone.cli", "station", "--connect", f"udpin:127.0.0.1:{port}",
                             "--no-console", "--tlog", str(workdir / "latency.tlog")], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    pilot = connect(f"udpout:127.0.0.1:{port}", PILOT_SYSID, PILOT_COMPID)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # the station answers once it has heard us
            send_heartbeat(pilot)
            if pilot.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2) is not None:
                break
        else:
            raise RuntimeError("the station did not answer")
        samples = []
        for d in decisions(n + 20, seed=11):
            msg = d.encode(pilot.mav)
            prefix = f"#{d.step} "
            t0 = time.perf_counter()
            pilot.mav.send(msg)
            wait_until = time.monotonic() + 5
            while time.monotonic() < wait_until:
                m = pilot.recv_match(type="STATUSTEXT", blocking=True, timeout=1.0)
                if m is not None and m.id == 0 and m.text.startswith(prefix):
                    samples.append((time.perf_counter() - t0) * 1e3)
                    break
            else:
                raise RuntimeError(f"no STATUSTEXT for step {d.step}")
            # Drain the rest of this decision's messages so the next measurement starts clean.
            while pilot.recv_match(blocking=True, timeout=0.002) is not None:
                pass
        samples = samples[20:]  # warm-up
        return {"n": len(samples), "median_ms": statistics.median(samples), "p99_ms": percentile(samples, 99)}
    finally:
        pilot.close()
        end_process(proc, 10, (signal.SIGTERM, signal.SIGKILL))


def plain_parse(path: Path, direct: bool = True) -> int:
    """pymavlink's plain read of a tlog, every message and nothing else: mavmmaplog (the reader the
    replay uses) when direct, else through mavutil.mavlink_connection(path) (which picks mavmmaplog too)."""
    conn = mavutil.mavmmaplog(str(path)) if direct else mavutil.mavlink_connection(str(path))
    n = 0
    while conn.recv_msg() is not None:
        n += 1
    conn.close()
    return n


def bench_replay(n_decisions: int, workdir: Path, repeats: int = 3) -> dict[str, float]:
    """Messages per second of `replay_log` and of pymavlink's plain parse, on the same large log."""
    # A station's log: vehicle telemetry, the pilot's decisions and the station's own texts and values.
    path = write_log(workdir / "large.tlog", n_decisions, telemetry_per_decision=6, seed=12, with_station=True)
    best_plain = best_conn = best_replay = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        n_plain = plain_parse(path)
        best_plain = min(best_plain, time.perf_counter() - t0)
        t0 = time.perf_counter()
        plain_parse(path, direct=False)
        best_conn = min(best_conn, time.perf_counter() - t0)
        t0 = time.perf_counter()
        result = replay_log(path)
        best_replay = min(best_replay, time.perf_counter() - t0)
    assert result.messages == n_plain and len(result.explanations) == n_decisions and result.live_match()
    return {"messages": n_plain, "bytes": path.stat().st_size, "decisions": n_decisions,
            "plain_msg_s": n_plain / best_plain, "conn_msg_s": n_plain / best_conn,
            "replay_msg_s": result.messages / best_replay,
            "ratio": best_plain / best_replay}


def bench_mission() -> dict:
    """Wall time of the demo's episodic mission at --speedup max (vehicle, station, pilot as processes)."""
    from xdrone.scenario.file import load_scenario
    from xdrone.scenario.launcher import run_scenario

    scenario = load_scenario(Path(__file__).resolve().parents[1] / "mission_files" / "demo-episodic.toml")
    with tempfile.TemporaryDirectory() as tmp:
        run = run_scenario(scenario, Path(tmp))
        steps = len(json.loads(run.flight_log.read_text())["steps"])
    return {"wall_s": run.wall_time_s, "steps": steps, "code": run.pilot_code}


def main(argv: list[str] | None = None) -> int:
    """Run the three measurements and print them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--decisions", type=int, default=500, help="decisions for the latency measurement")
    parser.add_argument("--log-decisions", type=int, default=10_000, help="decisions in the large replay log (about 17 messages each)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        lat = bench_latency(args.decisions, work)
        print(f"(1) decision -> STATUSTEXT latency over 127.0.0.1 ({lat['n']} decisions): "
              f"median {lat['median_ms']:.2f} ms, p99 {lat['p99_ms']:.2f} ms (target: median < 5 ms)")
        rep = bench_replay(args.log_decisions, work)
        print(f"(2) replay of a {rep['bytes'] / 1e6:.1f} MB log ({rep['messages']} messages, {rep['decisions']} decisions): "
              f"replay {rep['replay_msg_s']:,.0f} msg/s, pymavlink plain parse {rep['plain_msg_s']:,.0f} msg/s "
              f"(mavmmaplog; through mavlink_connection: {rep['conn_msg_s']:,.0f} msg/s), "
              f"ratio replay/plain {rep['ratio']:.2f} (target: >= 0.5)")
    m = bench_mission()
    print(f"(3) episodic mission at --speedup max (mission_files/demo-episodic.toml): {m['wall_s']:.1f} s wall time "
          f"for {m['steps']} steps, {m['wall_s'] / max(m['steps'], 1) * 1000:.0f} ms per step incl. start-up "
          f"(pilot exit code {m['code']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
