"""The vehicle's own view of a mission, for counting what it executed: a direct link, no faults on it.

Our vehicle keeps no onboard log (ArduPilot writes a DataFlash log of its GUIDED targets), so the
launcher stands in for one: when a mission has a [faults] table it opens one more vehicle link
that bypasses the relays and asks for POSITION_TARGET_LOCAL_NED (the GUIDED setpoint) at a
simulated rate. Every change of the setpoint is recorded, and so is every decision the vehicle
received and routed (the DEBUG_FLOAT_ARRAY "xrl" it forwards to every link). It sends no
heartbeat, so it is no ground station to the vehicle: it cannot hide a lost link from the
GCS failsafe.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

from protocol.decision import Decision, is_decision
from protocol.mavlink import VEHICLE_COMPID, VEHICLE_SYSID, connect, mavlink
from xdrone.scenario.link_signing import sign_connection

ONBOARD_SYSID = 250
"""System id of the onboard view's link (it sends only requests addressed to the vehicle)."""
TARGET_RATE_HZ = 50.0
"""Simulated rate of the setpoint samples asked for (capped by the vehicle's wall-clock stream cap)."""
REQUEST_EVERY_S = 2.0
"""Wall-clock seconds between repeats of the stream request (it also keeps the vehicle's route to us)."""
SAME_M = 1e-3
"""Two setpoints closer than this are the same target."""


@dataclass
class TargetChange:
    """The GUIDED setpoint became (north, east, down) at simulated time `time_s`."""

    time_s: float
    north: float
    east: float
    down: float


class OnboardView(threading.Thread):
    """Records the vehicle's setpoint changes and the decisions it routed, on a link of its own."""

    def __init__(self, link: str, passphrase: str | None = None) -> None:
        super().__init__(name="scenario-onboard-view", daemon=True)
        self.conn = connect(link, ONBOARD_SYSID, mavlink.MAV_COMP_ID_LOG)
        sign_connection(self.conn, passphrase)
        self.targets: list[TargetChange] = []
        self.decisions: set[int] = set()
        self.samples = 0
        self._halt = threading.Event()
        self.start()

    def _request(self) -> None:
        mav = self.conn.mav
        mav.request_data_stream_send(VEHICLE_SYSID, VEHICLE_COMPID, mavlink.MAV_DATA_STREAM_ALL, 0, 0)
        mav.command_long_send(VEHICLE_SYSID, VEHICLE_COMPID, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                              mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 1e6 / TARGET_RATE_HZ, 0, 0, 0, 0, 0)

    def run(self) -> None:
        last = 0.0
        while not self._halt.is_set():
            now = time.monotonic()
            if now - last > REQUEST_EVERY_S:
                last = now
                self._request()
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            if is_decision(msg):
                try:
                    self.decisions.add(Decision.from_message(msg).step)
                except ValueError:
                    pass  # not a decision the station would explain either
            elif msg.get_type() == "POSITION_TARGET_LOCAL_NED" and msg.get_srcSystem() == VEHICLE_SYSID:
                self.samples += 1
                t = self.targets[-1] if self.targets else None
                if t is None or math.dist((t.north, t.east, t.down), (msg.x, msg.y, msg.z)) > SAME_M:
                    self.targets.append(TargetChange(msg.time_boot_ms / 1000.0, msg.x, msg.y, msg.z))

    def close(self) -> None:
        """Stop listening."""
        self._halt.set()
        self.join(timeout=2.0)
        self.conn.close()
