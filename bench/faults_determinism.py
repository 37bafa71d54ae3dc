"""Determinism campaign, with the agent in the loop: repeated seeded flights, identical or not.

Each run starts its own processes at --speedup max, with the default sensor noise:
- a *mission*: a vehicle held from boot (`xdrone vehicle --lockstep`: the
  runner's boot hold), `xdrone station` on a second link writing its tlog, and `xdrone fly`
  (the shipped episodic-history model, lockstep on, the carried estimates on) for --steps steps;
  compared: the pilot's flight log (every decision with its Q-values, observation and estimates,
  every reward, the flown positions, ranges and times) and the decisions in the station's tlog;
- an `xdrone mission` run: the same three processes started by the mission launcher from a mission file
  (missions hold the vehicle from boot too); compared as above;
- a *Gymnasium* run: a held vehicle flown through `xdrone/MailboxFlight-v0` (a seeded episode of
  seeded random actions, then Gymnasium's `check_env`); compared: every observation, reward and
  info, the flown positions and times; counted: check_env passes.
A run counts as identical when all it shows equals the first run's, exactly (floats included).

    .venv/bin/python bench/faults_determinism.py                 # 50 runs of each (~25 min on 2 cores)
    .venv/bin/python bench/faults_determinism.py --runs 5
    .venv/bin/python bench/faults_determinism.py --runs 10 --no-lockstep   # the baseline: free-running pilot
    .venv/bin/python bench/faults_determinism.py --runs 20 --skip-mission --skip-gym   # `xdrone mission` only

Prints one line per run and the table of docs/faults/determinism.md; the last line is the summary.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from lockstep_support import start_held_vehicle  # noqa: E402
from protocol.mavlink import open_log  # noqa: E402
from xdrone.scenario.processes import XDRONE, end_process, free_udp_ports  # noqa: E402

MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"
WORLD = ("--mailbox-seed", "3")
PILOT_SYSID = 253


def _vehicle(ports: list[int], lockstep: bool) -> subprocess.Popen:
    """The vehicle: held from boot with lockstep, else plain `xdrone vehicle` (free running from boot)."""
    extra = [a for p in ports[1:] for a in ("--link", f"udpin:127.0.0.1:{p}")] + list(WORLD)
    if lockstep:
        return start_held_vehicle(ports[0], *extra)
    proc = subprocess.Popen([*XDRONE, "vehicle", "--link", f"udpin:127.0.0.1:{ports[0]}", "--speedup", "max", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if "ready" not in proc.stdout.readline():
        end_process(proc, 5)
        raise RuntimeError("the vehicle did not start")
    return proc


def tlog_decisions(path: Path) -> list[tuple]:
    """The pilot's decisions as the station logged them: (array_id, time_usec, data)."""
    log = open_log(path)
    out = []
    while True:
        msg = log.recv_match(type="DEBUG_FLOAT_ARRAY")
        if msg is None:
            return out
        if msg.get_srcSystem() == PILOT_SYSID:
            out.append((msg.array_id, msg.time_usec, tuple(msg.data)))


def mission_run(steps: int, seed: int, lockstep: bool, work: Path) -> dict:
    """One vehicle + station + pilot flight; what it shows."""
    pilot_port, station_port = free_udp_ports(2)
    tlog, flight = work / "session.tlog", work / "flight.json"
    vehicle = _vehicle([pilot_port, station_port], lockstep)
    station = subprocess.Popen([*XDRONE, "station", "--connect", f"udpout:127.0.0.1:{station_port}", "--tlog", str(tlog),
                                "--no-console", "--sysid", "1", "--max-decisions", str(steps), "--idle-timeout", "60"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        fly = subprocess.run([*XDRONE, "fly", "--model", str(MODEL), "--connect", f"udpout:127.0.0.1:{pilot_port}",
                              "--steps", str(steps), "--seed", str(seed), "--log", str(flight),
                              "--lockstep" if lockstep else "--no-lockstep"],
                             capture_output=True, text=True, timeout=600)
        if fly.returncode != 0:
            return {"error": (fly.stderr or fly.stdout).strip().splitlines()[-1:]}
        try:
            station.wait(60)  # it ends itself once it has explained every decision
        except subprocess.TimeoutExpired:
            pass
    finally:
        end_process(station, 10)
        end_process(vehicle, 10)
    return shown(flight, tlog)


def shown(flight: Path, tlog: Path) -> dict:
    """What a mission shows: the pilot's flight log, its decisions and lockstep record, the tlog's decisions."""
    log = json.loads(flight.read_text())
    decided = [(r["action"], r["q"], r["reward"], r["refused"], r["found"]) for r in log["steps"]]
    return {"flight": log["steps"], "decided": decided, "lockstep": log.get("lockstep", {}),
            "tlog": tlog_decisions(tlog)}


def tally(first: dict[str, str], same: dict[str, int], shown_by_key: dict) -> None:
    """Count, per key, whether this run showed what the first run did."""
    for key, value in shown_by_key.items():
        d = digest(value)
        first.setdefault(key, d)
        same[key] += d == first[key]


MISSION_FILE = """
[mission]
name = "determinism"
task = "episodic"
seed = {seed}
model = "{model}"
speedup = "max"
timeout_s = 300
[world]
mailbox_seed = 3
[run]
steps = {steps}
"""


def xmission_run(steps: int, seed: int, work: Path) -> dict:
    """One `xdrone mission` (the launcher starts vehicle, station and pilot); what it shows."""
    path = work / "m.toml"
    path.write_text(MISSION_FILE.format(seed=seed, model=MODEL, steps=steps))
    out = work / "out"
    run = subprocess.run([*XDRONE, "mission", str(path), "--out", str(out)], capture_output=True, text=True,
                         timeout=600)
    flight = out / "flight.json"
    if not flight.exists():
        return {"error": (run.stderr or run.stdout).strip().splitlines()[-1:]}
    return shown(flight, out / "session.tlog")


def gym_run(seed: int, steps: int, lockstep: bool) -> dict:
    """One held vehicle flown through the Gymnasium environment; what it shows, and whether check_env passed."""
    import gymnasium as gym
    import numpy as np
    from gymnasium.utils.env_checker import check_env

    import learner  # noqa: F401  (registers the environments)

    (port,) = free_udp_ports(1)
    vehicle = _vehicle([port], lockstep)
    try:
        env = gym.make("xdrone/MailboxFlight-v0", connect=f"udpout:127.0.0.1:{port}", task="episodic",
                       obs_mode="history", lockstep=lockstep).unwrapped
        link = env.backend.link
        obs, info = env.reset(seed=seed)
        shown = [(obs.tolist(), info, env.backend.position, link.state.time_s)]
        observed = [(obs.tolist(), info)]
        for action in np.random.default_rng(seed).integers(0, 4, steps):
            obs, reward, term, trunc, info = env.step(int(action))
            shown.append((obs.tolist(), reward, term, trunc, info, env.backend.position, link.state.range_m,
                          link.state.time_s))
            observed.append((obs.tolist(), reward, term, trunc, info))
            if term or trunc:
                break
        try:
            check_env(env, skip_render_check=True)
            checked = True
        except AssertionError:
            checked = False
        repeatable = link.lockstep.repeatable
        link.close()
        return {"shown": shown, "observed": observed, "check_env": checked, "repeatable": repeatable}
    finally:
        end_process(vehicle, 10)


def digest(obj) -> str:
    """A short fingerprint of what a run showed."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:12]


def main(argv: list[str] | None = None) -> int:
    """Run the campaign and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50, help="repeated runs of each kind (default 50)")
    ap.add_argument("--steps", type=int, default=12, help="decisions per mission run (default 12)")
    ap.add_argument("--gym-steps", type=int, default=6, help="steps of the seeded Gymnasium episode (default 6)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-lockstep", action="store_true", help="the baseline: pilot free-running, vehicle not held")
    ap.add_argument("--skip-gym", action="store_true")
    ap.add_argument("--skip-mission", action="store_true")
    ap.add_argument("--skip-xmission", action="store_true", help="skip the runs through `xdrone mission`")
    args = ap.parse_args(argv)
    lockstep = not args.no_lockstep
    first: dict[str, str] = {}
    same = {"flight": 0, "decided": 0, "tlog": 0, "gym": 0, "observed": 0, "xflight": 0, "xtlog": 0}
    counts = {"check_env": 0, "repeatable": 0, "errors": 0, "tlog_complete": 0, "xrepeatable": 0,
              "xtlog_complete": 0}
    xmission = lockstep and not args.skip_xmission  # the launcher always holds: no free-running baseline
    wall: list[float] = []
    holds: list[float] = []
    for i in range(args.runs):
        t0 = time.monotonic()
        parts = []
        if not args.skip_mission:
            with tempfile.TemporaryDirectory() as tmp:
                m = mission_run(args.steps, args.seed, lockstep, Path(tmp))
            if "error" in m:
                counts["errors"] += 1
                parts.append(f"mission ERROR {m['error']}")
            else:
                tally(first, same, {"flight": m["flight"], "decided": m["decided"], "tlog": m["tlog"]})
                counts["repeatable"] += bool(m["lockstep"].get("repeatable"))
                holds.append(m["lockstep"].get("longest_hold_s", 0.0))
                counts["tlog_complete"] += len(m["tlog"]) == len(m["flight"])
                parts.append(f"flight {digest(m['flight'])} tlog {digest(m['tlog'])} ({len(m['tlog'])} decisions)")
        if xmission:
            with tempfile.TemporaryDirectory() as tmp:
                m = xmission_run(args.steps, args.seed, Path(tmp))
            if "error" in m:
                counts["errors"] += 1
                parts.append(f"xdrone mission ERROR {m['error']}")
            else:
                tally(first, same, {"xflight": m["flight"], "xtlog": m["tlog"]})
                counts["xrepeatable"] += bool(m["lockstep"].get("repeatable"))
                counts["xtlog_complete"] += len(m["tlog"]) == len(m["flight"])
                parts.append(f"xdrone mission {digest(m['flight'])} tlog {digest(m['tlog'])}")
        if not args.skip_gym:
            g = gym_run(args.seed + 7, args.gym_steps, lockstep)
            tally(first, same, {"gym": g["shown"], "observed": g["observed"]})
            d = digest(g["shown"])
            counts["check_env"] += g["check_env"]
            parts.append(f"gym {d} check_env {'pass' if g['check_env'] else 'FAIL'}")
        wall.append(time.monotonic() - t0)
        print(f"run {i + 1:3d}: " + "  ".join(parts) + f"  ({wall[-1]:.1f} s)", flush=True)
    n = args.runs
    mode = "lockstep" if lockstep else "free-running (--no-lockstep)"
    print(f"\n| {mode}, {n} runs | identical to run 1 |\n|---|---|")
    if not args.skip_mission:
        print(f"| pilot's actions, Q-values and rewards ({args.steps} decisions) | {same['decided']} of {n} |")
        print(f"| pilot's whole flight log (also the flown positions, ranges, times: floats) | {same['flight']} of {n} |")
        print(f"| station tlog's decisions | {same['tlog']} of {n} (complete in {counts['tlog_complete']}) |")
        print(f"| pilot held the clock from boot, no lapse | {counts['repeatable']} of {n} |")
        if holds:
            print(f"| longest hold between two grants (wall clock; the pilot's heartbeat thread keeps it) | "
                  f"{max(holds):.2f} s |")
    if xmission:
        print(f"| `xdrone mission`: the pilot's whole flight log | {same['xflight']} of {n} |")
        print(f"| `xdrone mission`: station tlog's decisions | {same['xtlog']} of {n} "
              f"(complete in {counts['xtlog_complete']}) |")
        print(f"| `xdrone mission`: held from boot, no lapse | {counts['xrepeatable']} of {n} |")
    if not args.skip_gym:
        print(f"| Gymnasium observations, rewards, infos ({args.gym_steps}-step seeded episode) | {same['observed']} of {n} |")
        print(f"| the same and the flown positions and times (floats) | {same['gym']} of {n} |")
        print(f"| `check_env` passed | {counts['check_env']} of {n} |")
    print(f"\nmedian wall time per run {sorted(wall)[len(wall) // 2]:.1f} s; errors {counts['errors']}")
    kind = {"gym": "gym", "observed": "gym", "xflight": "x", "xtlog": "x"}
    skipped = {"gym": args.skip_gym, "x": not xmission, "m": args.skip_mission}
    ran = [k for k in same if not skipped[kind.get(k, "m")]]
    ok = all(same[k] == n for k in ran) and counts["check_env"] == (0 if args.skip_gym else n)
    print(f"determinism ({mode}): " + ", ".join(f"{k} {same[k]}/{n}" for k in ran)
          + f", check_env {counts['check_env']}/{n}")
    return 0 if ok or not lockstep else 1


if __name__ == "__main__":
    sys.exit(main())
