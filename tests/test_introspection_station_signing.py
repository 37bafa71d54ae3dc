"""The ground station with MAVLink 2 signing: it explains only decisions signed with the key, and signs its texts.

A real Station on a real udpin socket, pilots as pymavlink clients (unsigned, wrong key,
replayed bytes, right key); the station is stepped in the test's thread.
"""

from __future__ import annotations

import hashlib
import socket
import time

from pymavlink import mavutil

from introspection.station import Station
from introspection.tlog import TlogWriter
from introspection.replay import replay_log
from protocol.decision import Decision
from protocol.mavlink import connect, new_codec
from protocol.signing import apply_signing, key_from_passphrase
from xdrone.scenario.processes import free_udp_port

M = mavutil.mavlink
KEY = key_from_passphrase("station-key")


def pilot(port: int, key: bytes | None, system: int):
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=system, source_component=191,
                                      dialect="ardupilotmega")
    apply_signing(conn, key)
    return conn


def decision(step: int) -> Decision:
    return Decision(step=step, action=step % 4, q=(4.0, 3.0, 2.0, 1.0), r_max=100.0, x_cell=3, y_cell=4)


def serve(station: Station, until, timeout: float = 5.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end and not until():
        station.poll(0.05)


def test_the_station_explains_only_signed_decisions_and_signs_its_texts(tmp_path):
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}")
    apply_signing(conn, KEY)
    warnings: list[str] = []
    pilots = [pilot(port, None, 240), pilot(port, key_from_passphrase("other"), 241), pilot(port, KEY, 253)]
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        with TlogWriter(tmp_path / "s.tlog") as tlog:
            station = Station([conn], tlog, on_warning=warnings.append)
            unsigned, wrong, right = pilots
            decision(1).send(unsigned)
            decision(2).send(wrong)
            codec = new_codec(253, 191)
            apply_signing(codec, KEY, link_id=5)
            captured = decision(3).encode().pack(codec)
            raw.sendto(captured, ("127.0.0.1", port))
            serve(station, lambda: station.decisions >= 1 and sum(station.rejected.values()) >= 2)
            raw.sendto(captured, ("127.0.0.1", port))  # the same signed bytes again
            decision(4).send(right)
            serve(station, lambda: station.decisions >= 2 and station.rejected["replayed"] >= 1)
        assert station.decisions == 2 and station.bad_decisions == 0
        assert station.rejected == {"unsigned": 1, "bad signature": 1, "replayed": 1}
        assert sorted(w for w in warnings if w.startswith("signing:")) == [
            "signing: rejecting bad signature messages (counted)", "signing: rejecting replayed messages (counted)",
            "signing: rejecting unsigned messages (counted)"]
        # what the station sent back (to the last sender, the right-key pilot) is signed with the key
        got = []
        end = time.monotonic() + 5
        while time.monotonic() < end and not any(m.get_type() == "STATUSTEXT" for m in got):
            msg = right.recv_match(blocking=True, timeout=0.1)
            if msg is not None:
                got.append(msg)
        texts = [m for m in got if m.get_type() == "STATUSTEXT"]
        assert texts and all(m.get_srcSystem() == 252 for m in texts)
        for m in got:
            buf = bytes(m.get_msgbuf())
            assert buf[2] & M.MAVLINK_IFLAG_SIGNED and hashlib.sha256(KEY + buf[:-6]).digest()[:6] == buf[-6:]
        # the tlog holds the two explained decisions only, and replays without a key
        result = replay_log(tmp_path / "s.tlog")
        assert [e.decision.step for e in result.explanations] == [3, 4]
    finally:
        raw.close()
        for c in pilots:
            c.close()
        conn.close()
