"""MAVProxy operates `xdrone vehicle` through its standard input, as a user at its prompt would.

The vehicle has two links: MAVProxy on one, a pymavlink observer on the other that checks the
flight from the vehicle's own telemetry. MAVProxy's output is checked for what a user sees.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from test_mavlink_support import MISSIONS, VehicleProcess, client

pytestmark = pytest.mark.slow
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
    """A pymavlink client on the vehicle's other link, keeping the latest telemetry."""

    def __init__(self, port: int) -> None:
        self.conn = client(port, 254, 190)
        self.latest: dict = {}
        self.reached: list[int] = []
        self.texts: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        last_hb = 0.0
        while not self._stop.is_set():
            if time.monotonic() - last_hb > 0.5:
                last_hb = time.monotonic()
                self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None or msg.get_srcSystem() != 1:
                continue
            kind = msg.get_type()
            self.latest[kind] = msg
            if kind == "MISSION_ITEM_REACHED":
                self.reached.append(msg.seq)
            elif kind == "STATUSTEXT":
                self.texts.append(msg.text)

    def wait(self, cond, timeout: float, what: str):
        """Wait (wall clock) until cond(latest) is true."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                if cond(self.latest):
                    return
            except KeyError:
                pass
            time.sleep(0.05)
        raise AssertionError(f"vehicle telemetry never showed {what}; latest: {self.latest.get('LOCAL_POSITION_NED')}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.conn.close()


def test_mavproxy_guided_mission_rtl_and_landing(tmp_path):
    veh = VehicleProcess(links=2, speedup="10")
    mp = obs = None
    try:
        obs = Observer(veh.ports[1])
        mp = MavProxy(f"udpout:127.0.0.1:{veh.ports[0]}", tmp_path)
        mp.expect(r"Detected vehicle 1:1")
        # MAVLink-FTP gets a NAK, so MAVProxy falls back to the parameter protocol at once
        t0 = time.monotonic()
        mp.expect(r"Received \d+ parameters", timeout=30)
        assert time.monotonic() - t0 < 15
        mp.send("param set DISARM_DELAY 0")  # keep it armed on the ground between our commands
        obs.wait(lambda t: t["PARAM_VALUE"].param_id == "DISARM_DELAY" and t["PARAM_VALUE"].param_value == 0, 10,
                 "the PARAM_VALUE echo (sent to every link)")
        mp.send("param show DISARM_DELAY")
        mp.expect(r"DISARM_DELAY\s+0(\.0+)?\b")
        mp.send("mode GUIDED")
        mp.expect(r"DO_SET_MODE: ACCEPTED")
        mp.expect(r"GUIDED>")
        deadline = time.monotonic() + 30
        while True:  # the pre-arm checks pass once GPS and the estimator have settled
            mp.send("arm throttle")
            m = mp.expect(r"COMPONENT_ARM_DISARM: (ACCEPTED|FAILED)")
            if m.group(1) == "ACCEPTED" or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert m.group(1) == "ACCEPTED"
        mp.expect(r"\bARMED")
        mp.send("takeoff 5")
        mp.expect(r"NAV_TAKEOFF: ACCEPTED")
        obs.wait(lambda t: t["LOCAL_POSITION_NED"].z < -4.8, 30, "the takeoff to 5 m")

        # a guided move to a point 6 m north, 4 m east of home
        geo = _geo()
        lat, lon, _ = geo.to_lla(6.0, 4.0, 0.0)
        mp.send(f"guided {lat:.7f} {lon:.7f} 5")
        mp.expect(r"DO_REPOSITION: ACCEPTED")
        obs.wait(lambda t: math.hypot(t["LOCAL_POSITION_NED"].x - 6, t["LOCAL_POSITION_NED"].y - 4) < 0.2,
                 30, "arrival at the guided target")

        # a QGC WPL 110 mission, flown in AUTO to its end
        mp.send(f"wp load {MISSIONS / 'square.waypoints'}")
        mp.expect(r"Loaded 7 waypoints")
        mp.expect(r"Sent all 7 waypoints")
        mp.expect(r"MISSION_ACK: TYPE_MISSION: ACCEPTED")
        mp.send("mode AUTO")
        mp.expect(r"AUTO>")
        mp.expect(r"AP: Reached command #6", timeout=60)
        # the observer reads in its own thread: give it a moment to catch up with MAVProxy
        obs.wait(lambda t: obs.reached[-5:] == [2, 3, 4, 5, 6], 10, f"items 2..6 reached ({obs.reached})")
        obs.wait(lambda t: math.hypot(t["LOCAL_POSITION_NED"].x - 10, t["LOCAL_POSITION_NED"].y - 10) < 1.0, 10,
                 "the vehicle at the last waypoint")

        # RTL: back to home and land
        mp.send("mode RTL")
        mp.expect(r"RTL>")
        mp.expect(r"DISARMED", timeout=90)
        obs.wait(lambda t: not t["HEARTBEAT"].base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 10, "disarmed")
        obs.wait(lambda t: math.hypot(t["LOCAL_POSITION_NED"].x, t["LOCAL_POSITION_NED"].y) < 1.0
                 and abs(t["LOCAL_POSITION_NED"].z) < 0.3, 10, "the vehicle on the ground at home")
        obs.wait(lambda t: t["EXTENDED_SYS_STATE"].landed_state == M.MAV_LANDED_STATE_ON_GROUND, 10, "landed state")
        assert any("Land complete" in t for t in obs.texts)
    finally:
        if obs is not None:
            obs.close()
        code = mp.close() if mp is not None else 0
        assert veh.stop() == 0, veh.output()
    assert code is not None


def _geo():
    from autopilot.vehicle import VehicleConfig
    from flightsim.geo import GeoOrigin

    c = VehicleConfig()
    return GeoOrigin(c.home_lat, c.home_lon, c.home_alt)
