"""Helpers for the MAVLink endpoint and client tests (no tests here).

- ``InProcess``: a Vehicle + Endpoint driven step by step in the test's own thread, with a
  pymavlink client on a real UDP socket: deterministic, no background threads.
- ``VehicleProcess``: ``xdrone vehicle`` as a real process on a free port (port 0: the ready
  line says which), ended by its own handle.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from pymavlink import mavutil
from xdrone.scenario.processes import free_udp_port  # noqa: F401  (re-exported to the vehicle tests)

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "mission_files"
GCS_SYS, GCS_COMP = 255, 190


def free_tcp_port() -> int:
    """A TCP port nobody is listening on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def client(port: int, system: int = GCS_SYS, component: int = GCS_COMP):
    """A pymavlink MAVLink 2 client sending to the vehicle's udpin port."""
    os.environ["MAVLINK20"] = "1"
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=system,
                                      source_component=component, dialect="ardupilotmega")
    conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return conn


class InProcess:
    """A vehicle and its endpoint stepped by the test, with one pymavlink client."""

    def __init__(self, links: int = 1, **config) -> None:
        from autopilot.mavlink.endpoint import Endpoint
        from autopilot.mavlink.links import open_link
        from autopilot.vehicle import Vehicle, VehicleConfig

        self.vehicle = Vehicle(VehicleConfig(**config))
        self.links = [open_link("udpin:127.0.0.1:0") for _ in range(links)]
        self.ports = [link.sock.getsockname()[1] for link in self.links]
        # no wall-clock cap: the test steps far faster than real time and counts per simulated second
        self.endpoint = Endpoint(self.vehicle, self.links, wall_cap_hz=0)
        self.gcs = client(self.ports[0])
        self.clients = [self.gcs]
        self._last_hb = 0.0
        self.inbox: list = []
        self.cursor = 0
        self.advance(0.1)

    def advance(self, sim_s: float) -> list:
        """Run `sim_s` simulated seconds, servicing the endpoint at 60 Hz; returns what the GCS received."""
        v, ep = self.vehicle, self.endpoint
        out = []
        end = v.time_s + sim_s - 1e-9
        while v.time_s < end:
            v.run_for(1.0 / 60.0)
            ep.service()
            out.extend(self.drain())
            if time.monotonic() - self._last_hb > 0.5:  # keep the GCS failsafe quiet
                self._last_hb = time.monotonic()
                self.gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
        self.inbox.extend(out)
        return out

    def drain(self, conn=None) -> list:
        """Every message waiting at a client, without blocking."""
        conn = conn or self.gcs
        out = []
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                return out
            if msg.get_type() != "BAD_DATA":
                out.append(msg)

    def wait_for(self, kind: str, cond=lambda m: True, sim_timeout: float = 10.0, sent: list | None = None):
        """The next unread `kind` message at the GCS satisfying `cond` (advancing as needed); None on timeout.

        Messages before the match count as read; those after it stay for the next wait_for.
        """
        v = self.vehicle
        end = v.time_s + sim_timeout
        while True:
            while self.cursor < len(self.inbox):
                msg = self.inbox[self.cursor]
                self.cursor += 1
                if sent is not None:
                    sent.append(msg)
                if msg.get_type() == kind and cond(msg):
                    return msg
            if v.time_s >= end:
                return None
            self.advance(1.0 / 60.0)

    def skip(self) -> None:
        """Mark every message received so far as read."""
        self.cursor = len(self.inbox)

    def command(self, cmd: int, *params: float, timeout: float = 5.0):
        """COMMAND_LONG and its ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        self.gcs.mav.command_long_send(1, 1, cmd, 0, *p)
        return self.wait_for("COMMAND_ACK", lambda m: m.command == cmd, timeout)

    def ready_to_arm(self, timeout: float = 20.0) -> None:
        """Advance until the pre-arm checks pass."""
        v = self.vehicle
        end = v.time_s + timeout
        while v.prearm_failures() and v.time_s < end:
            self.advance(0.25)
        assert not v.prearm_failures(), v.prearm_failures()

    def takeoff(self, alt: float = 5.0) -> None:
        """GUIDED, arm, take off and wait at altitude."""
        M = mavutil.mavlink
        self.ready_to_arm()
        assert self.command(M.MAV_CMD_DO_SET_MODE, 1, 4).result == 0
        assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        assert self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt).result == 0
        end = self.vehicle.time_s + 20
        while self.vehicle.position_ned[2] > -(alt - 0.15) and self.vehicle.time_s < end:
            self.advance(0.25)
        self.advance(2.0)

    def close(self) -> None:
        """Close the clients and the endpoint."""
        for c in self.clients:
            c.close()
        self.endpoint.close()


class VehicleProcess:
    """`xdrone vehicle` as a real process; its stdout is collected by a reader thread."""

    def __init__(self, *args: str, links: int = 1, speedup: str = "max", extra_links: tuple[str, ...] = ()) -> None:
        cmd = [sys.executable, "-m", "xdrone.cli", "vehicle", "--speedup", speedup]
        for _ in range(links):
            cmd += ["--link", "udpin:127.0.0.1:0"]
        for link in extra_links:
            cmd += ["--link", link]
        cmd += list(args)
        self.proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.ports: list[int] = []
        end = time.monotonic() + 60
        while time.monotonic() < end and self.proc.poll() is None:
            ready = [ln for ln in self.lines if "ready on" in ln]
            if ready:
                self.ports = [int(p) for p in re.findall(r"udpin:127\.0\.0\.1:(\d+)", ready[0])]
                break
            time.sleep(0.05)
        if not self.ports:
            self.stop()
            raise RuntimeError("vehicle did not become ready:\n" + "".join(self.lines))

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def output(self) -> str:
        """Everything the process printed so far."""
        return "".join(self.lines)

    def stop(self, timeout: float = 15.0) -> int:
        """SIGTERM, then kill after `timeout`; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._reader.join(5)
        return self.proc.returncode


def wait_msg(conn, kind: str, cond=lambda m: True, timeout: float = 10.0, heartbeat: bool = True):
    """Receive until a `kind` message satisfying `cond` arrives (wall-clock timeout); None if not."""
    end = time.monotonic() + timeout
    last_hb = 0.0
    while time.monotonic() < end:
        if heartbeat and time.monotonic() - last_hb > 0.5:
            last_hb = time.monotonic()
            conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.1)
        if msg is not None and cond(msg):
            return msg
    return None


def vehicle_alive(conn, timeout: float = 20.0) -> bool:
    """The vehicle answers a PARAM_REQUEST_READ (asked again each second: the fuzz it forwards can fill our socket)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        conn.mav.param_request_read_send(1, 1, b"WPNAV_SPEED", -1)
        if wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "WPNAV_SPEED", 1.0) is not None:
            return True
    return False
