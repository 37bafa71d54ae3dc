"""A MAVLink listener on its own vehicle link: sees the station's texts as any ground station would.

It also injects a mission's GPS dropout (`gps_dropout`), since it is the launcher's one link
that talks to the vehicle like a ground station.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from protocol.decision import is_decision
from protocol.mavlink import (MONITOR_SYSID, STATION_COMPID, VEHICLE_COMPID, VEHICLE_SYSID, connect, mavlink,
                              send_heartbeat)
from xdrone.scenario.gps_dropout import GpsDropout
from xdrone.scenario.link_signing import sign_connection
from xdrone.scenario.processes import check_stopped


class Monitor(threading.Thread):
    """Collects the STATUSTEXT the station sends (short forms start with '#<step> ')."""

    def __init__(self, link: str, station_sysid: int, passphrase: str | None = None,
                 gps_dropout: tuple[float, float] | None = None, show: Callable[[str], None] | None = None) -> None:
        super().__init__(name="scenario-monitor", daemon=True)
        self.station = (station_sysid, STATION_COMPID)
        self.conn = connect(link, MONITOR_SYSID, STATION_COMPID)
        sign_connection(self.conn, passphrase)
        self.station_texts: list[str] = []
        self.steps_explained: set[int] = set()
        self.last_text_at = time.monotonic()
        self.decision_time_s: float | None = None
        """Simulated time of the last decision routed to this link (the pilot's clock, from its time_usec)."""
        self.dropout = GpsDropout(*gps_dropout) if gps_dropout else None
        self.show = show
        """Called with each decision's short form ("#12 Right 100% 24st: ...") the first time it arrives."""
        self._halt = threading.Event()
        self.start()

    def run(self) -> None:
        last_hb = 0.0
        while not self._halt.is_set():
            now = time.monotonic()
            if now - last_hb > 1.0:  # the vehicle's udpin link learns our address from it
                last_hb = now
                send_heartbeat(self.conn)
                # The monitor needs texts only: spare the vehicle the telemetry on this link.
                self.conn.mav.request_data_stream_send(VEHICLE_SYSID, VEHICLE_COMPID, mavlink.MAV_DATA_STREAM_ALL, 0, 0)
                if self.dropout is not None:
                    self.dropout.request_rates(self.conn.mav)
            if self.dropout is not None:
                self.dropout.tick(self.conn.mav)
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            if self.dropout is not None and msg.get_srcSystem() == VEHICLE_SYSID:
                self.dropout.on_message(msg)
            if is_decision(msg):
                self.decision_time_s = msg.time_usec / 1e6
            if msg.get_type() != "STATUSTEXT" or (msg.get_srcSystem(), msg.get_srcComponent()) != self.station:
                continue
            self.station_texts.append(msg.text)
            self.last_text_at = time.monotonic()
            if msg.text.startswith("#"):
                head = msg.text[1:].split(" ", 1)[0]
                if head.isdigit() and int(head) not in self.steps_explained:
                    self.steps_explained.add(int(head))
                    if self.show is not None:
                        self.show(msg.text)

    def wait_for_step(self, step: int, timeout: float, quiet_s: float | None = None) -> bool:
        """Wait (wall clock) until the station's explanation of `step` has been seen.

        With `quiet_s` (a lossy link, where that explanation may never come) also stop once the
        station has said nothing for `quiet_s` seconds.
        """
        deadline = time.monotonic() + timeout
        while step not in self.steps_explained:
            check_stopped()
            now = time.monotonic()
            if now > deadline or (quiet_s is not None and now - self.last_text_at > quiet_s):
                return False
            time.sleep(0.02)
        return True

    def close(self) -> None:
        """Stop listening."""
        self._halt.set()
        self.join(timeout=2.0)
        self.conn.close()
