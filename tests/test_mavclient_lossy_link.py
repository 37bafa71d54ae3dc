"""The pilot (mavclient) flies through a slow or lossy link (a UDP relay adding latency or dropping packets).

Every wait for the vehicle's answer counts wall-clock time, and a resent command recognises its own earlier
success (a resent NAV_TAKEOFF answered "already flying"). The pilot holds the vehicle's clock (lockstep, its
default) through the same relay: lost grants and lost answers are sent again.
"""

from __future__ import annotations

import heapq
import json
import random
import select
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

from xdrone.scenario.processes import XDRONE, free_udp_ports

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"


class Relay(threading.Thread):
    """Forwards UDP between a client (which sends to `listen`) and a server at `to`, delaying and dropping packets."""

    def __init__(self, listen: int, to: int, latency_s: float, loss: float, seed: int = 1) -> None:
        super().__init__(name="relay", daemon=True)
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", listen))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.server = ("127.0.0.1", to)
        self.client: tuple[str, int] | None = None
        self.latency_s, self.loss, self.rng = latency_s, loss, random.Random(seed)
        self.queue: list[tuple[float, int, socket.socket, bytes, tuple]] = []
        self.count = 0
        self.dropped = 0
        self.halt = threading.Event()
        self.start()

    def _schedule(self, sock: socket.socket, data: bytes, dest: tuple) -> None:
        if self.rng.random() < self.loss:
            self.dropped += 1
            return
        self.count += 1
        heapq.heappush(self.queue, (time.monotonic() + self.latency_s, self.count, sock, data, dest))

    def run(self) -> None:
        while not self.halt.is_set():
            wait = max(0.0, min(0.01, self.queue[0][0] - time.monotonic())) if self.queue else 0.01
            ready, _, _ = select.select([self.front, self.back], [], [], wait)
            for sock in ready:
                data, addr = sock.recvfrom(65535)
                if sock is self.front:
                    self.client = addr
                    self._schedule(self.back, data, self.server)
                elif self.client is not None:
                    self._schedule(self.front, data, self.client)
            now = time.monotonic()
            while self.queue and self.queue[0][0] <= now:
                _, _, sock, data, dest = heapq.heappop(self.queue)
                sock.sendto(data, dest)

    def close(self) -> None:
        self.halt.set()
        self.join(timeout=2.0)
        self.front.close()
        self.back.close()


# Latency and loss in one flight (cheaper than a flight each): 100 ms latency fails a pilot that waits for an
# ACK in simulated time, 20 % loss one that takes the answer to its own resend ("already flying") as fatal.
@pytest.mark.parametrize("latency_s, loss", [(0.1, 0.2)], ids=["100ms-loss20"])
def test_pilot_flies_through_a_slow_lossy_relay(tmp_path, vehicle_process, latency_s, loss):
    vehicle_port = vehicle_process().ports[0]
    (relay_port,) = free_udp_ports(1)
    relay = None
    try:
        relay = Relay(relay_port, vehicle_port, latency_s, loss)
        log = tmp_path / "flight.json"
        res = subprocess.run([*XDRONE, "fly", "--model", str(MODEL), "--connect", f"udpout:127.0.0.1:{relay_port}",
                              "--start", "20,20", "--steps", "4", "--no-estimates", "--log", str(log)],
                             capture_output=True, text=True, timeout=240)
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
        flown = json.loads(log.read_text())
        steps = flown["steps"]
        assert 1 <= len(steps) <= 4
        assert flown["lockstep"]["active"]  # the grants of simulated time survived the loss too (resent, idempotent)
        # No station listens: each decision is sent once and kept, and the pilot never waits for an acknowledgement
        delivery = flown["delivery"]
        assert delivery["stations_heard"] == 0 and delivery["wait_s"] == 0 and delivery["resends"] == 0
        assert delivery["sent"] == len(steps) and delivery["unacknowledged_steps"] == list(range(len(steps)))
        if loss:
            assert relay.dropped > 0
    finally:
        if relay is not None:
            relay.close()
