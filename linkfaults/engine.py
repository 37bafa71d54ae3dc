"""The relay: one UDP socket where clients send (listen), one that talks to the target, one thread.

Datagrams from whoever sends to the listening socket go to the target; the target's answers go
back to the last such sender (as a pymavlink udpin end answers its last peer). Each direction
has its own fault model (`model.DirectionFaults`). Deliveries wait in one heap ordered by due
time; the thread sleeps in select() until the next one is due or a datagram arrives, so no
thread sleeps per packet and the delays are the model's, not the scheduler's.
"""

from __future__ import annotations

import heapq
import json
import os
import select
import socket
import threading
import time
from pathlib import Path
from typing import Callable

from protocol.errors import XdroneError
from linkfaults.model import DIRECTIONS, DirectionFaults, FaultConfig

READ_BURST = 64
"""Datagrams read from one socket per wake-up before the heap is looked at again."""
IDLE_WAKE_S = 0.5
"""Longest select() wait with nothing due (the stop request also wakes it at once)."""


def parse_endpoint(text: str, prefix: str, option: str) -> tuple[str, int]:
    """'udpin:HOST:PORT' (or udpout:) -> (host, port); XdroneError naming the option otherwise."""
    if not text.startswith(prefix):
        raise XdroneError(f"{option} must be {prefix}HOST:PORT, got {text!r}")
    host, _, port = text[len(prefix):].rpartition(":")
    try:
        number = int(port)
    except ValueError:
        raise XdroneError(f"{option} must be {prefix}HOST:PORT with a numeric port, got {text!r}") from None
    if not host or not 0 <= number <= 65535:
        raise XdroneError(f"{option} must be {prefix}HOST:PORT with a port in 0..65535, got {text!r}")
    return host, number


class Relay:
    """A bidirectional UDP relay that injects `faults` in each direction; start() / stop(), or a `with` block."""

    def __init__(self, listen: tuple[str, int], to: tuple[str, int], faults: FaultConfig | None = None,
                 name: str = "relay", clock: Callable[[], float] = time.monotonic) -> None:
        self.faults = faults or FaultConfig()
        self.name = name
        self.clock = clock
        self.to = to
        self.directions = {d: DirectionFaults(self.faults, d) for d in DIRECTIONS}
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.front.bind(listen)
            self.back.bind((to[0] if to[0] in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
        except OSError as exc:
            self.front.close()
            self.back.close()
            raise XdroneError(f"cannot listen on udpin:{listen[0]}:{listen[1]}: {exc.strerror or exc}") from None
        for s in (self.front, self.back):
            s.setblocking(False)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.listen = self.front.getsockname()
        self.peer: tuple[str, int] | None = None
        self.unanswerable = 0
        """Answers from the target before anyone talked to the listening end (nowhere to send them)."""
        self.send_errors = 0
        self._heap: list[tuple[float, int, int, bytes]] = []
        self._seq = 0
        self._wake_r, self._wake_w = os.pipe()
        self._halt = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.started_at: float | None = None

    @property
    def port(self) -> int:
        """The listening port (useful when it was chosen by the OS: listen port 0)."""
        return self.listen[1]

    def start(self) -> Relay:
        """Start relaying in a background thread."""
        self.started_at = self.clock()
        self._thread.start()
        return self

    def stop(self) -> dict:
        """Stop (datagrams still queued are not delivered), close the sockets; return the stats. Idempotent."""
        if self._halt.is_set():
            return self.stats()
        self._halt.set()
        os.write(self._wake_w, b"x")
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self.front.close()
        self.back.close()
        return self.stats()

    def __enter__(self) -> Relay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stats(self) -> dict:
        """Counts per direction and the configuration, JSON-ready."""
        with self._lock:
            return {"name": self.name, "listen": f"udpin:{self.listen[0]}:{self.listen[1]}",
                    "to": f"udpout:{self.to[0]}:{self.to[1]}", "faults": self.faults.describe(),
                    "directions": {d: f.counts.as_dict() for d, f in self.directions.items()},
                    "queued": len(self._heap), "unanswerable": self.unanswerable, "send_errors": self.send_errors}

    def write_stats(self, path: Path) -> None:
        """Write `stats()` as JSON."""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.stats(), indent=2))

    # -- the loop ------------------------------------------------------------------------------
    def _push(self, direction: int, deliveries: list[tuple[float, bytes]]) -> None:
        for due, data in deliveries:
            self._seq += 1
            heapq.heappush(self._heap, (due, self._seq, direction, data))

    def _read(self, sock: socket.socket, now: float) -> None:
        forward = sock is self.front
        model = self.directions[DIRECTIONS[0] if forward else DIRECTIONS[1]]
        for _ in range(READ_BURST):
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ECONNREFUSED reported for an earlier send: nothing to read
                return
            with self._lock:
                if forward:
                    self.peer = addr
                elif self.peer is None:
                    self.unanswerable += 1
                    continue
                self._push(0 if forward else 1, model.schedule(data, now))

    def _next_timeout(self, now: float) -> float:
        wake = now + IDLE_WAKE_S
        if self._heap:
            wake = min(wake, self._heap[0][0])
        for f in self.directions.values():
            if f.next_expiry is not None:
                wake = min(wake, f.next_expiry)
        return max(wake - now, 0.0)

    def _deliver(self, now: float) -> None:
        with self._lock:
            for i, f in enumerate(self.directions.values()):
                self._push(i, f.expire(now))
            while self._heap and self._heap[0][0] <= now:
                _, _, direction, data = heapq.heappop(self._heap)
                try:
                    if direction == 0:
                        self.back.sendto(data, self.to)
                    elif self.peer is not None:
                        self.front.sendto(data, self.peer)
                except OSError:  # a full buffer or a peer that went away: counted, as a real link loses it
                    self.send_errors += 1

    def _run(self) -> None:
        socks = [self.front, self.back, self._wake_r]
        while not self._halt.is_set():
            ready, _, _ = select.select(socks, [], [], self._next_timeout(self.clock()))
            now = self.clock()
            for s in ready:
                if s == self._wake_r:
                    continue
                self._read(s, now)
            self._deliver(self.clock())
