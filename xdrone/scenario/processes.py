"""Child processes of a mission: started with their output in log files, ended by their own handle."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO

from protocol.errors import XdroneError

XDRONE = [sys.executable, "-m", "xdrone.cli"]


def free_udp_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """`n` distinct UDP ports that are free on `host` right now (chosen by the OS)."""
    socks, ports = [], []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((host, 0))
            socks.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in socks:
            s.close()
    return ports


def free_udp_port(host: str = "127.0.0.1") -> int:
    """One UDP port that is free on `host` right now."""
    return free_udp_ports(1, host)[0]


def end_process(proc: subprocess.Popen, timeout: float = 10.0,
                signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)) -> int:
    """End `proc` by its own handle: each signal in turn, waiting `timeout` s after each."""
    for sig in signals:
        if proc.poll() is not None:
            break
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            continue
    if proc.poll() is None:  # every signal ignored: SIGKILL cannot be, so this is the last word
        proc.kill()
        proc.wait(timeout)
    return proc.returncode


class Child:
    """One `xdrone` subcommand running as a child process, its output copied to a log file."""

    def __init__(self, name: str, args: list[str], log_path: Path, passthrough: bool = False,
                 ready_marker: str | None = None) -> None:
        self.name = name
        self.log_path = log_path
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log: IO[str] = log_path.open("w")
        self.ready = threading.Event()
        self._marker = ready_marker
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen([*XDRONE, *args], stdin=subprocess.DEVNULL,
                                     stdout=None if passthrough else subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)
        self.last_error = ""
        self._threads = []
        if self.proc.stdout is not None:
            self._threads.append(self._pump(self.proc.stdout, check_ready=True))
        self._threads.append(self._pump(self.proc.stderr, check_ready=False, is_err=True))
        if ready_marker is None:
            self.ready.set()

    def _pump(self, stream, check_ready: bool, is_err: bool = False) -> threading.Thread:
        def run() -> None:
            for line in stream:
                self._log.write(line)
                self._log.flush()
                if is_err and line.strip():
                    self.last_error = line.strip()
                if check_ready and self._marker and self._marker in line:
                    self.ready.set()
        t = threading.Thread(target=run, name=f"{self.name}-output", daemon=True)
        t.start()
        return t

    def wait_ready(self, timeout: float) -> None:
        """Wait for the ready line; fail with the child's own last error when it died."""
        deadline = time.monotonic() + timeout
        while not self.ready.wait(0.05):
            if self.proc.poll() is not None:
                raise XdroneError(f"{self.name} exited with code {self.proc.returncode}: {self.last_error or 'no message'}")
            if time.monotonic() > deadline:
                raise XdroneError(f"{self.name} was not ready within {timeout:g} s (see {self.log_path})")

    def wait(self, timeout: float) -> int | None:
        """Wait for the process to end by itself; None on timeout."""
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = 10.0) -> int:
        """End the process: SIGINT, then SIGTERM, then SIGKILL, each with a timeout."""
        end_process(self.proc, timeout)
        for t in self._threads:
            t.join(timeout=2.0)
        self._log.close()
        return self.proc.returncode
