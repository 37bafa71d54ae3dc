"""Signing campaign: unsigned, wrong-key, replayed, stale and right-key traffic, and its cost.

Run from the repository root:  .venv/bin/python bench/faults_signing.py [--per-kind 1000] [--rounds 3] [--doc]

Part 1. `xdrone vehicle --speedup max --signing PASSPHRASE` with two links. A signed observer on
link 2 records every PARAM_VALUE echo. Each attacker sends `--per-kind` PARAM_SETs of
FENCE_ALT_MAX whose value says who sent it (100 * kind + 1 + 0.05 * index):

- unsigned: a pymavlink client without a key;
- wrong key: a client signing with another passphrase's key;
- stale: signed with the right key, a new stream whose timestamps are 2 minutes old;
- forged: wrong key, in the right-key client's own stream with a far-future timestamp (a lock-out
  attempt against pymavlink's order of checks), each followed by one genuine packet that must work;
- right key: the operator's client;
- replayed: the right-key packets captured and sent again (after a sentinel value), from another
  address and on the other link.

An echo of a value means the vehicle obeyed that packet. Part 2: the cost of signing, as the
wall time of 120 simulated seconds at --speedup max with a client receiving telemetry, with and
without --signing, in alternating rounds (median and range). Prints one table (with --doc writes
it into docs/faults/signing.md between its markers); the last line is the campaign's summary.
"""

from __future__ import annotations

import argparse
import re
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from protocol.mavlink import mavlink as M, mavutil, new_codec  # noqa: E402
from protocol.signing import (NEW_STREAM_WINDOW, TICKS_PER_S, apply_signing, key_from_passphrase,  # noqa: E402
                              signing_timestamp)
from xdrone.scenario.processes import end_process, free_udp_ports  # noqa: E402

PASSPHRASE = "signing-campaign"
KEY, WRONG = key_from_passphrase(PASSPHRASE), key_from_passphrase("not-the-key")
KINDS = ("unsigned", "wrong key", "stale", "forged", "right key", "replayed")
DOC = ROOT / "docs" / "faults" / "signing.md"
BEGIN, END = "<!-- signing-table -->", "<!-- /signing-table -->"
PARAM = b"FENCE_ALT_MAX"


def value(kind: int, i: int) -> float:
    return 100.0 * kind + 1.0 + 0.05 * i


def decode(v: float) -> tuple[int, int]:
    kind = int(v // 100)
    return kind, int(round((v - 100.0 * kind - 1.0) / 0.05))


class Vehicle:
    """`xdrone vehicle` with its output collected."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "xdrone.cli", "vehicle", "--speedup", "max", *args],
                                     cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout), daemon=True)
        self._reader.start()
        end = time.monotonic() + 60
        while not any("ready on" in ln for ln in self.lines):
            if time.monotonic() > end or self.proc.poll() is not None:
                raise RuntimeError("vehicle not ready: " + "".join(self.lines))
            time.sleep(0.05)

    def stop(self) -> int:
        code = end_process(self.proc, signals=(signal.SIGTERM, signal.SIGKILL))
        self._reader.join(5)
        return code

    def wait(self, timeout: float = 300.0) -> int:
        code = self.proc.wait(timeout)
        self._reader.join(5)
        return code


class Observer(threading.Thread):
    """A signed client recording the FENCE_ALT_MAX echoes in order."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=254, source_component=190,
                                               dialect="ardupilotmega")
        apply_signing(self.conn, KEY, link_id=9)
        self.echoes: list[float] = []
        self.stop_flag = threading.Event()
        self.start()

    def run(self) -> None:
        last = 0.0
        while not self.stop_flag.is_set():
            if time.monotonic() - last > 0.5:
                last = time.monotonic()
                self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = self.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
            if msg is not None and msg.param_id == "FENCE_ALT_MAX":
                self.echoes.append(msg.param_value)

    def wait_for(self, v: float, timeout: float = 30.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(abs(e - v) < 1e-3 for e in self.echoes):
                return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self.stop_flag.set()
        self.join(5)
        self.conn.close()


def codec(system: int, key: bytes | None, link_id: int = 0, stamp: int | None = None):
    """A packer for one attacker; `stamp` fixes pymavlink's own (non-monotonic) signing timestamp."""
    c = new_codec(system, 190)
    if stamp is None:
        apply_signing(c, key, link_id=link_id)
    else:
        c.signing.secret_key, c.signing.sign_outgoing, c.signing.link_id = key, True, link_id
        c.signing.timestamp = stamp
    return c


def param_set(c, v: float) -> bytes:
    return bytes(M.MAVLink_param_set_message(1, 1, PARAM, v, M.MAV_PARAM_TYPE_REAL32).pack(c))


def attack(per_kind: int) -> dict:
    ports = free_udp_ports(2)
    veh = Vehicle("--signing", PASSPHRASE, "--link", f"udpin:127.0.0.1:{ports[0]}",
                  "--link", f"udpin:127.0.0.1:{ports[1]}")
    obs = Observer(ports[1])
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(3)]
    sent = dict.fromkeys(KINDS, 0)
    genuine_after_forged = 0
    try:
        operator = codec(255, KEY, link_id=0)
        to0, to1 = ("127.0.0.1", ports[0]), ("127.0.0.1", ports[1])
        packers = {"unsigned": codec(240, None), "wrong key": codec(241, WRONG),
                   "stale": codec(242, KEY, stamp=signing_timestamp() - NEW_STREAM_WINDOW - 60 * TICKS_PER_S)}
        for _ in range(20):  # the observer is a peer of link 2 and hears the echoes before anything is counted
            socks[0].sendto(param_set(operator, 5.0), to0)
            if obs.wait_for(5.0, 1.0):
                break
        obs.echoes.clear()
        captured = []
        for i in range(per_kind):
            for k, name in enumerate(KINDS[:3]):
                socks[0].sendto(param_set(packers[name], value(k, i)), to0)
                sent[name] += 1
            forger = codec(255, WRONG, link_id=0, stamp=(1 << 47) + i)
            socks[0].sendto(param_set(forger, value(3, i)), to0)
            sent["forged"] += 1
            buf = param_set(operator, value(4, i))
            captured.append(buf)
            socks[0].sendto(buf, to0)
            sent["right key"] += 1
            if i % 50 == 49:
                obs.wait_for(value(4, i), 10)  # flow control: the vehicle has read this far
        genuine_after_forged = sent["right key"]  # each right-key packet followed a forged one in its stream
        sentinel = 999.0
        socks[0].sendto(param_set(operator, sentinel), to0)
        obs.wait_for(sentinel, 10)
        mark = len(obs.echoes)
        for i, buf in enumerate(captured):
            socks[1 + i % 2].sendto(buf, to0 if i % 2 == 0 else to1)
            sent["replayed"] += 1
            if i % 50 == 49:  # flow control with a fresh genuine packet (values past the captured ones)
                fresh = value(4, per_kind + 1 + i // 50)
                socks[0].sendto(param_set(operator, fresh), to0)
                obs.wait_for(fresh, 10)
        final = value(4, per_kind)  # one more genuine packet: everything before it has been read
        socks[0].sendto(param_set(operator, final), to0)
        obs.wait_for(final, 10)
        time.sleep(0.5)
        before, after = obs.echoes[:mark], obs.echoes[mark:]
    finally:
        for s in socks:
            s.close()
        obs.close()
        code = veh.stop()
    obeyed = dict.fromkeys(KINDS, 0)
    for v in before:
        if abs(v - 999.0) > 1e-3 and v < 500:
            obeyed[KINDS[decode(v)[0]]] += 1
    obeyed["replayed"] = sum(1 for v in after if v < 500 and decode(v)[0] == 4 and decode(v)[1] < per_kind)
    out = "".join(veh.lines)
    counts = re.search(r"signing rejected (\d+) unsigned, (\d+) bad signature, (\d+) replayed", out)
    texts = out.count("signing: rejecting")
    return {"sent": sent, "obeyed": obeyed, "code": code, "texts": texts,
            "rejected": tuple(map(int, counts.groups())) if counts else None, "genuine_after_forged": genuine_after_forged}


def cost(rounds: int, sim_s: float) -> dict[str, list[float]]:
    """Wall seconds of `sim_s` simulated at max speed, with a client taking telemetry, unsigned and signed."""
    walls: dict[str, list[float]] = {"unsigned": [], "signed": []}
    for _ in range(rounds):
        for name in walls:
            port = free_udp_ports(1)[0]
            veh = Vehicle("--link", f"udpin:127.0.0.1:{port}", "--duration", str(sim_s),
                          *(["--signing", PASSPHRASE] if name == "signed" else []))
            sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sink.setblocking(False)
            hello = codec(255, KEY if name == "signed" else None)
            sink.sendto(bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(hello)), ("127.0.0.1", port))
            while veh.proc.poll() is None:  # drain the telemetry, as a ground station would
                try:
                    while True:
                        sink.recv(65535)
                except BlockingIOError:
                    time.sleep(0.005)
            veh.wait()
            sink.close()
            m = re.search(r"\(([\d.]+)x real time\)", "".join(veh.lines))
            walls[name].append(sim_s / float(m.group(1)))  # the factor has 3-4 digits; the wall time only 1 decimal
    return walls


def table(res: dict, walls: dict[str, list[float]], per_kind: int, sim_s: float) -> str:
    lines = [f"`.venv/bin/python bench/faults_signing.py --per-kind {per_kind} --rounds {len(walls['signed'])} "
             f"--sim {sim_s:g}`", "",
             "| traffic | sent | obeyed |", "|---|---|---|"]
    for kind in KINDS:
        lines.append(f"| {kind} | {res['sent'][kind]} | {res['obeyed'][kind]} |")
    u, b, r = res["rejected"] or ("?", "?", "?")
    lines += ["", f"Vehicle's counts: {u} unsigned, {b} bad signature, {r} replayed (stale included); "
              f"{res['texts']} rejection notices on stderr (one per link and kind of first rejection). "
              f"Right-key packets obeyed although each came after a forged far-future one in the same stream: "
              f"{res['obeyed']['right key']} of {res['genuine_after_forged']}.", ""]
    if walls["unsigned"]:
        med = {k: statistics.median(v) for k, v in walls.items()}
        lines += ["| vehicle, one telemetry client | wall s for %g s simulated, median (range) | real-time factor |" % sim_s,
                  "|---|---|---|"]
        for k, v in walls.items():
            lines.append(f"| {k} | {med[k]:.2f} ({min(v):.2f}-{max(v):.2f}) | {sim_s / med[k]:.0f}x |")
        lines.append(f"\nSigning costs {100 * (med['signed'] / med['unsigned'] - 1):+.1f} % wall time "
                     f"({len(walls['signed'])} alternating rounds each).")
    return "\n".join(lines)


def write_doc(text: str) -> None:
    doc = DOC.read_text()
    head, rest = doc.split(BEGIN, 1)
    DOC.write_text(head + BEGIN + "\n" + text + "\n" + END + rest.split(END, 1)[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-kind", type=int, default=1000, help="PARAM_SETs per kind of traffic (default 1000)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the cost measurement (0: skip it)")
    ap.add_argument("--sim", type=float, default=120.0, help="simulated seconds per cost round (default 120)")
    ap.add_argument("--doc", action="store_true", help="write the table into docs/faults/signing.md")
    args = ap.parse_args(argv)
    res = attack(args.per_kind)
    walls = cost(args.rounds, args.sim) if args.rounds > 0 else {"unsigned": [], "signed": []}
    text = table(res, walls, args.per_kind, args.sim)
    print(text)
    if args.doc:
        write_doc(text)
    bad = sum(res["obeyed"][k] for k in KINDS if k != "right key")
    ok = bad == 0 and res["code"] == 0 and res["obeyed"]["right key"] == res["sent"]["right key"]
    print(f"signing: {sum(res['sent'].values())} PARAM_SETs, {bad} obeyed without the key or replayed, "
          f"{res['obeyed']['right key']} of {res['sent']['right key']} right-key ones obeyed")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
