"""Fuzz campaign: 100 000 packets into the vehicle, a signed vehicle and the ground station.

Run from the repository root:  .venv/bin/python bench/faults_fuzz.py [--packets 100000] [--seed 0] [--doc]

Targets, each a real process on a real UDP port (tests/fuzz_packets.py makes the packets):

- ``vehicle``: `xdrone vehicle --speedup max`; every `--checkpoint` packets a control client asks
  a PARAM_REQUEST_READ and waits for the answer (the vehicle is alive and has read what came
  before). Afterwards the control client flies: GUIDED, arm, take off to 5 m, a 5 m GUIDED move
  north, LAND.
- ``vehicle-signed``: the same with `--signing`, the fuzz including SETUP_SIGNING with random
  keys; everything is unsigned, so everything but RADIO_STATUS/RADIO must be refused (counted),
  and the key must be the same afterwards: the signed control client still flies.
- ``station``: `xdrone station --no-console` recording a tlog; the checkpoint is a valid decision
  from a control pilot and the station's explanation of it. Afterwards the tlog is replayed:
  every explanation the station sent must be of a valid decision (their steps are numbered from
  VALID_STEP0), and the replay must refuse as many decisions as the station counted invalid.

Crashes: the process ended, a traceback, or a handler error ("could not be handled", "error
handling"). Prints one table (and with --doc writes it into docs/faults/fuzz.md between its
markers); the last line is the campaign's summary for bench/faults.py.
"""

from __future__ import annotations

import argparse
import math
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "tests"))  # the fuzz generator is a test helper, not product code

from fuzz_packets import KINDS, NEVER_SENT, VALID_STEP0, FuzzGenerator  # noqa: E402
from mavlink_support import vehicle_alive, wait_msg  # noqa: E402
from introspection.replay import iter_log, replay_log  # noqa: E402
from protocol.decision import Decision, is_decision  # noqa: E402
from protocol.mavlink import STATION_SYSID, mavlink as M, mavutil  # noqa: E402
from protocol.signing import apply_signing, key_from_passphrase  # noqa: E402
from xdrone.scenario.processes import end_process, free_udp_port  # noqa: E402

PASSPHRASE = "fuzz-campaign"
DOC = ROOT / "docs" / "faults" / "fuzz.md"
BEGIN, END = "<!-- fuzz-table -->", "<!-- /fuzz-table -->"


class Process:
    """An xdrone subcommand with its output collected by a thread."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "xdrone.cli", *args], cwd=ROOT, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout), daemon=True)
        self._reader.start()

    def wait_for(self, text: str, timeout: float = 60.0) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end and self.proc.poll() is None:
            for line in list(self.lines):
                if text in line:
                    return line
            time.sleep(0.05)
        raise RuntimeError(f"no {text!r} from {self.proc.args}: {''.join(self.lines)[-2000:]}")

    def stop(self) -> int:
        code = end_process(self.proc, signals=(signal.SIGTERM, signal.SIGKILL))
        self._reader.join(5)
        return code

    @property
    def output(self) -> str:
        return "".join(self.lines)


def control_client(port: int, system: int, key: bytes | None):
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=system, source_component=190,
                                      dialect="ardupilotmega")
    apply_signing(conn, key)
    conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return conn


def command(conn, cmd: int, *params: float, tries: int = 20) -> int | None:
    p = list(params) + [0.0] * (7 - len(params))
    for _ in range(tries):
        conn.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = wait_msg(conn, "COMMAND_ACK", lambda m: m.command == cmd, 1.0)
        if ack is not None and ack.result == M.MAV_RESULT_ACCEPTED:
            return ack.result
        time.sleep(0.2)  # pre-arm checks settling, or a lost packet
    return None if ack is None else ack.result


def fly_after(conn) -> str:
    """GUIDED, arm, take off to 5 m, move 5 m north, LAND; what happened, in a few words."""
    conn.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_ALL, 10, 1)
    command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196, tries=2)  # a known state: disarmed
    if command(conn, M.MAV_CMD_DO_SET_MODE, 1, 4) != 0:
        return "GUIDED refused"
    if command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, tries=60) != 0:
        return "arming refused"
    if command(conn, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5) != 0:
        return "takeoff refused"
    pos = wait_msg(conn, "LOCAL_POSITION_NED", lambda m: m.z < -4.8, 60)
    if pos is None:
        return "did not climb to 5 m"
    goal = (pos.x + 5.0, pos.y)
    conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                goal[0], goal[1], -5.0, 0, 0, 0, 0, 0, 0, 0, 0)
    pos = wait_msg(conn, "LOCAL_POSITION_NED", lambda m: math.hypot(m.x - goal[0], m.y - goal[1]) < 0.2, 60)
    if pos is None:
        return "did not reach the GUIDED target"
    if command(conn, M.MAV_CMD_DO_SET_MODE, 1, 9) != 0:
        return "LAND refused"
    hb = wait_msg(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == 1 and not m.base_mode & 128, 120)
    return "flew: takeoff, 5 m move, landed" if hb is not None else "did not land"


def blast(sock, port: int, gen: FuzzGenerator, n: int, every: int, checkpoint) -> tuple[float, int]:
    """Send `n` fuzz datagrams, calling checkpoint() every `every`; wall seconds and failed checkpoints."""
    t0, failed = time.monotonic(), 0
    for i, (_kind, buf) in enumerate(gen.packets(n)):
        sock.sendto(buf, ("127.0.0.1", port))
        if i % every == every - 1 and not checkpoint():
            failed += 1
            if failed >= 3:
                break
    return time.monotonic() - t0, failed


def crashes(proc: Process, code: int) -> int:
    """Exit code not 0, tracebacks and handler errors in the output (each printed, for the record)."""
    out = proc.output
    found = [ln for ln in out.splitlines() if "Traceback" in ln or "could not be handled" in ln or "error handling" in ln]
    for line in ([f"exit code {code}"] if code != 0 else []) + found:
        print(f"  crash: {line}", flush=True)
    return (code != 0) + len(found)


def run_vehicle(n: int, seed: int, every: int, signed: bool) -> dict:
    key = key_from_passphrase(PASSPHRASE) if signed else None
    port = free_udp_port()
    args = ["vehicle", "--speedup", "max", "--link", f"udpin:127.0.0.1:{port}"]
    proc = Process(*args, *(["--signing", PASSPHRASE] if signed else []))
    proc.wait_for("ready on")
    gen = FuzzGenerator(seed, exclude=frozenset() if signed else NEVER_SENT)
    conn = control_client(port, 255, key)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        wall, failed = blast(sock, port, gen, n, every, lambda: vehicle_alive(conn, 30.0))
        mission = fly_after(conn) if proc.proc.poll() is None else "vehicle gone"
    finally:
        sock.close()
        conn.close()
        code = proc.stop()
    out = proc.output
    stats = re.search(r"MAVLink (\d+) received, (\d+) dropped .*?, (\d+) handler errors", out)
    rejected = re.search(r"signing rejected (\d+) unsigned, (\d+) bad signature, (\d+) replayed", out)
    return {"target": "vehicle (signed)" if signed else "vehicle", "counts": dict(gen.counts), "ids": len(gen.ids),
            "wall": wall, "failed_checkpoints": failed, "crashes": crashes(proc, code),
            "handler_errors": int(stats.group(3)) if stats else None,
            "received": int(stats.group(1)) if stats else None,
            "rejected": sum(map(int, rejected.groups())) if rejected else None, "mission": mission}


def run_station(n: int, seed: int, every: int, workdir: Path) -> dict:
    port = free_udp_port()
    tlog = workdir / "station-fuzz.tlog"
    proc = Process("station", "--no-console", "--connect", f"udpin:127.0.0.1:{port}", "--tlog", str(tlog))
    proc.wait_for("listening on")
    gen_system = 250
    gen = FuzzGenerator(seed, system=gen_system, target_system=STATION_SYSID)
    pilot = control_client(port, 253, None)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    step = [VALID_STEP0 + 10 * n]  # checkpoint decisions: valid, numbered past the fuzz's own

    def explained() -> bool:  # sent again every 2 s: the flood before it can fill the station's socket
        step[0] += 1
        decision = Decision(step=step[0], action=0, q=(4.0, 3.0, 2.0, 1.0), r_max=100.0, x_cell=1, y_cell=1)
        for _ in range(15):
            decision.send(pilot)
            if wait_msg(pilot, "STATUSTEXT", lambda m: m.text.startswith(f"#{step[0]} "), 2.0) is not None:
                return True
        return False

    try:
        wall, failed = blast(sock, port, gen, n, every, explained)
    finally:
        sock.close()
        pilot.close()
        code = proc.stop()
    closing = re.search(r"explained (\d+) decisions \((\d+) bad[,)]", proc.output)  # "(N bad, M duplicates ignored)"
    arrived = {"valid": 0, "corrupt": 0}  # what the station received (it records everything): the rest the
    for msg in iter_log(tlog):            # kernel dropped, the sender outpacing the reader between checkpoints
        if msg.get_type() == "DEBUG_FLOAT_ARRAY" and is_decision(msg) and msg.get_srcSystem() == gen_system:
            valid = VALID_STEP0 <= msg.data[4] < VALID_STEP0 + 10 * n
            arrived["valid" if valid else "corrupt"] += 1
    replay = replay_log(tlog)
    texts = replay.station_texts()
    shown = [int(m.group(1)) for t in texts if (m := re.match(r"#(\d+) ", t))]
    return {"target": "station", "counts": dict(gen.counts), "ids": len(gen.ids), "wall": wall,
            "failed_checkpoints": failed, "crashes": crashes(proc, code),
            "explained": int(closing.group(1)) if closing else None, "bad": int(closing.group(2)) if closing else None,
            "corrupt_shown": sum(1 for s in shown if s < VALID_STEP0),
            "valid_shown": sum(1 for s in shown if VALID_STEP0 <= s < VALID_STEP0 + 10 * n),
            "replay_invalid": len(replay.invalid_decisions), "checkpoints": step[0] - VALID_STEP0 - 10 * n,
            "arrived": arrived}


def table(results: list[dict], n: int, seed: int) -> str:
    names = [r["target"] for r in results]
    lines = [f"Seed {seed}, {n} packets per target (`.venv/bin/python bench/faults_fuzz.py --packets {n} --seed {seed}`)",
             "", "| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for kind in KINDS:
        lines.append(f"| {kind} | " + " | ".join(str(r["counts"][kind]) for r in results) + " |")

    def row(label, fn):
        lines.append(f"| {label} | " + " | ".join(fn(r) for r in results) + " |")

    row("message ids sent", lambda r: str(r["ids"]))
    row("packets/s sent (generating them and checkpoints included)",
        lambda r: f"{sum(r['counts'].values()) / r['wall']:.0f}")
    row("checkpoints failed", lambda r: str(r["failed_checkpoints"]))
    row("crashes (exit, traceback, handler error)", lambda r: str(r["crashes"]))
    row("vehicle: messages read (BAD_DATA included) / handler errors",
        lambda r: f"{r['received']} / {r['handler_errors']}" if "received" in r else "")
    row("vehicle: refused by signing", lambda r: str(r["rejected"]) if r.get("rejected") is not None else "")
    row("vehicle: flight afterwards", lambda r: r.get("mission", ""))
    row("station: corrupt decisions counted invalid (of arrived; sent)",
        lambda r: f"{r['bad']} of {r['arrived']['corrupt']}; {r['counts']['corrupt_decision']}" if "bad" in r else "")
    row("station: corrupt decisions explained", lambda r: str(r["corrupt_shown"]) if "bad" in r else "")
    row("station: valid decisions explained (of arrived; sent)",
        lambda r: f"{r['valid_shown']} of {r['arrived']['valid']}; {r['counts']['decision']}" if "bad" in r else "")
    row("station: checkpoint decisions explained", lambda r: str(r["checkpoints"]) if "bad" in r else "")
    row("station: replay refuses the same (count)", lambda r: str(r["replay_invalid"]) if "bad" in r else "")
    return "\n".join(lines)


def write_doc(text: str) -> None:
    doc = DOC.read_text()
    if BEGIN not in doc or END not in doc:
        raise SystemExit(f"{DOC} has no {BEGIN} ... {END} markers")
    head, rest = doc.split(BEGIN, 1)
    DOC.write_text(head + BEGIN + "\n" + text + "\n" + END + rest.split(END, 1)[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packets", type=int, default=100_000, help="packets per target (default 100000)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the packets (default 0)")
    ap.add_argument("--checkpoint", type=int, default=2000, help="packets between liveness checks (default 2000)")
    ap.add_argument("--targets", default="vehicle,vehicle-signed,station", help="comma-separated targets")
    ap.add_argument("--doc", action="store_true", help="write the table into docs/faults/fuzz.md")
    args = ap.parse_args(argv)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for target in args.targets.split(","):
            t0 = time.monotonic()
            if target in ("vehicle", "vehicle-signed"):
                results.append(run_vehicle(args.packets, args.seed, args.checkpoint, target == "vehicle-signed"))
            elif target == "station":
                results.append(run_station(args.packets, args.seed, args.checkpoint, Path(tmp)))
            else:
                raise SystemExit(f"unknown target {target!r}")
            print(f"{target}: done in {time.monotonic() - t0:.0f} s", flush=True)
    text = table(results, args.packets, args.seed)
    print(text)
    if args.doc:
        write_doc(text)
    total = sum(sum(r["counts"].values()) for r in results)
    bad = sum(r["crashes"] + r["failed_checkpoints"] for r in results)
    shown = sum(r.get("corrupt_shown", 0) for r in results)
    flights = [r["mission"] for r in results if "mission" in r]
    exact = all(r["bad"] == r["arrived"]["corrupt"] == r["replay_invalid"] and r["valid_shown"] == r["arrived"]["valid"]
                for r in results if "bad" in r)
    ok = bad == 0 and shown == 0 and exact and all(f.startswith("flew") for f in flights)
    print(f"fuzz: {total} packets into {len(results)} targets, {bad} crashes or failed checkpoints, "
          f"{shown} corrupt decisions explained, station counts {'exact' if exact else 'NOT exact'}, "
          f"flights after: {'; '.join(flights) or 'none'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
