"""A MAVLink listener on its own vehicle link: sees the station's texts as any ground station would."""

from __future__ import annotations

import os
import threading
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from introspection.mavlink import STATION_COMPID  # noqa: E402

MONITOR_SYSID = 251


class Monitor(threading.Thread):
    """Collects the STATUSTEXT the station sends (short forms start with '#<step> ')."""

    def __init__(self, connect: str, station_sysid: int) -> None:
        super().__init__(name="mission-monitor", daemon=True)
        self.station = (station_sysid, STATION_COMPID)
        self.conn = mavutil.mavlink_connection(connect, source_system=MONITOR_SYSID, source_component=190)
        self.station_texts: list[str] = []
        self.steps_explained: set[int] = set()
        self._halt = threading.Event()
        self.start()

    def run(self) -> None:
        last_hb = 0.0
        while not self._halt.is_set():
            now = time.monotonic()
            if now - last_hb > 1.0:  # the vehicle's udpin link learns our address from it
                last_hb = now
                self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                # The monitor needs texts only: spare the vehicle the telemetry on this link.
                self.conn.mav.request_data_stream_send(1, 1, mavutil.mavlink.MAV_DATA_STREAM_ALL, 0, 0)
            msg = self.conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.1)
            if msg is None or (msg.get_srcSystem(), msg.get_srcComponent()) != self.station:
                continue
            self.station_texts.append(msg.text)
            if msg.text.startswith("#"):
                head = msg.text[1:].split(" ", 1)[0]
                if head.isdigit():
                    self.steps_explained.add(int(head))

    def wait_for_step(self, step: int, timeout: float) -> bool:
        """Wait (wall clock) until the station's explanation of `step` has been seen."""
        deadline = time.monotonic() + timeout
        while step not in self.steps_explained:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def close(self) -> None:
        """Stop listening."""
        self._halt.set()
        self.join(timeout=2.0)
        self.conn.close()
