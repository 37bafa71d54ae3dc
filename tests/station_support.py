"""What the ground-station tests share: a pymavlink pilot that sends decisions, and a MAVSDK client script."""

from __future__ import annotations

import textwrap
import time

from protocol.decision import Decision
from protocol.mavlink import connect, mavlink
from protocol.statustext import Reassembler


class Pilot:
    """The pilot's side of the link: sends decisions, collects what the station says."""

    def __init__(self, port: int, station: tuple[int, int] = (252, 190)) -> None:
        self.conn = connect(f"udpout:127.0.0.1:{port}", 253, 191)
        self.station = station
        self.received: list = []
        self.texts = Reassembler()
        self.whole: list[str] = []

    def close(self) -> None:
        self.conn.close()

    def pump(self, timeout: float) -> None:
        msg = self.conn.recv_match(blocking=True, timeout=timeout)
        while msg is not None:
            if (msg.get_srcSystem(), msg.get_srcComponent()) == self.station:
                self.received.append(msg)
                if msg.get_type() == "STATUSTEXT":
                    whole = self.texts.add(msg)
                    if whole is not None:
                        self.whole.append(whole.text)
            msg = self.conn.recv_match(blocking=False)

    def wait_for_station(self, timeout: float = 10.0) -> None:
        """Heartbeat until the station's heartbeat comes back (it answers the peers it has heard)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4)
            self.pump(0.1)
            if any(m.get_type() == "HEARTBEAT" for m in self.received):
                return
        raise AssertionError("no heartbeat from the station")

    def wait_texts(self, n: int, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.whole) < n and time.monotonic() < deadline:
            self.pump(0.05)
        assert len(self.whole) >= n, f"got {len(self.whole)} of {n} texts: {self.whole}"

    def explain(self, ds: list[Decision], timeout: float = 10.0) -> None:
        """Send decisions one by one, each after the previous one's two texts arrived."""
        for d in ds:
            start = len(self.whole)
            d.send(self.conn)
            self.wait_texts(start + 2, timeout)


MAVSDK_CLIENT = textwrap.dedent('''
    import asyncio, sys
    from mavsdk import ComponentType
    from mavsdk.asyncio import Mavsdk
    from mavsdk.mavsdk import Configuration
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async def main(port, seconds):
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(cfg) as m:
            await m.add_any_connection(f"udpin://127.0.0.1:{port}")
            print("LISTENING", flush=True)
            system = await m.first_autopilot(timeout_s=60.0)
            print("READY", flush=True)
            async def collect():
                async for s in TelemetryAsync(system).subscribe_status_text():
                    print("TEXT " + s.text, flush=True)
            try:
                await asyncio.wait_for(collect(), seconds)
            except asyncio.TimeoutError:
                pass

    asyncio.run(main(int(sys.argv[1]), float(sys.argv[2])))
''')
