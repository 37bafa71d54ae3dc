"""Ground stations beside the vehicle for the client tests (no tests here).

- ``MavProxy``: mavproxy.py with commands typed at its prompt and its output read back.
- ``Observer``: a pymavlink client on one of the vehicle's links (signing with a key if given) that sends GCS
  heartbeats and keeps what the vehicle sends; tests open them through conftest's `observer` fixture.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path

from pymavlink import mavutil

from mavlink_support import client
from protocol.signing import apply_signing

M = mavutil.mavlink
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
MODULES = "wp,param,arm,mode,cmdlong,misc,ftp,fence,rally,log,signing,link"


class MavProxy:
    """mavproxy.py with commands written to its stdin and its output collected by a thread."""

    def __init__(self, master: str, cwd: Path) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(MAVPROXY), f"--master={master}", "--no-state", f"--default-modules={MODULES}"],
            cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.out = ""
        self._cursor = 0
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            chunk = self.proc.stdout.read(1)  # prompts have no newline: read characters
            if not chunk:
                return
            with self._lock:
                self.out += chunk

    def send(self, line: str) -> None:
        """Type one command at the prompt."""
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout: float = 20.0) -> re.Match:
        """Wait for `pattern` in the output printed since the last match (wall-clock timeout)."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                m = rx.search(self.out, self._cursor)
            if m:
                self._cursor = m.end()
                return m
            time.sleep(0.05)
        raise AssertionError(f"MAVProxy did not print {pattern!r} within {timeout} s; output:\n{self.out[-3000:]}")

    def arm(self, timeout: float = 30.0) -> str:
        """"arm throttle" until the vehicle accepts (its pre-arm checks pass once GPS and the estimator have
        settled) or `timeout` wall seconds pass; returns the last COMPONENT_ARM_DISARM result."""
        deadline = time.monotonic() + timeout
        while True:
            self.send("arm throttle")
            m = self.expect(r"COMPONENT_ARM_DISARM: (ACCEPTED|FAILED)")
            if m.group(1) == "ACCEPTED" or time.monotonic() > deadline:
                return m.group(1)
            time.sleep(0.5)

    def close(self) -> int:
        """Close stdin (which ends MAVProxy); kill it if it lingers."""
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        self._reader.join(5)
        return self.proc.returncode


class Observer:
    """A pymavlink client on one of the vehicle's links: GCS heartbeats out, the vehicle's telemetry kept.

    `latest` holds the vehicle's (system 1) newest message of each type, `reached` the MISSION_ITEM_REACHED
    items, `texts` its STATUSTEXTs, `params` its PARAM_VALUEs. With `key` it signs, and `rejected` counts what
    arrived without a valid signature for that key.
    """

    def __init__(self, port: int, key: bytes | None = None) -> None:
        if key is None:
            self.conn = client(port, 254, 190)
        else:  # no unsigned heartbeat first: the vehicle would count (and announce) a rejection on this link
            self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=254,
                                                   source_component=190, dialect="ardupilotmega")
            apply_signing(self.conn, key)
        self.latest: dict = {}
        self.reached: list[int] = []
        self.texts: list[str] = []
        self.params: list[tuple[str, float]] = []
        self.rejected = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        last_hb = 0.0
        while not self._stop.is_set():
            if time.monotonic() - last_hb > 0.5:
                last_hb = time.monotonic()
                self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "BAD_DATA":
                if str(getattr(msg, "reason", "")).startswith("Invalid signature"):
                    self.rejected += 1  # anything from the vehicle that is not signed with the key
                continue
            if msg.get_srcSystem() != 1:
                continue
            self.latest[kind] = msg
            if kind == "MISSION_ITEM_REACHED":
                self.reached.append(msg.seq)
            elif kind == "STATUSTEXT":
                self.texts.append(msg.text)
            elif kind == "PARAM_VALUE":
                self.params.append((msg.param_id, msg.param_value))

    def wait(self, cond, timeout: float, what: str) -> None:
        """Wait (wall clock) until cond(latest) is true; a message cond reads that has not come yet counts as false."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                if cond(self.latest):
                    return
            except KeyError:
                pass
            time.sleep(0.05)
        raise AssertionError(f"the vehicle never showed {what}; latest position "
                             f"{self.latest.get('LOCAL_POSITION_NED')}, params {self.params[-5:]}, "
                             f"texts {self.texts[-5:]}")

    def close(self) -> None:
        """Stop the thread and close the connection (again: nothing)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(5)
        self.conn.close()
