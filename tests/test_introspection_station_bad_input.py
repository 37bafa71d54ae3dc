"""The ground station given bad input: it counts corrupt decisions instead of explaining them, keeps no
message per decision or unknown id, and under fuzz over real UDP explains only the valid decisions."""

from __future__ import annotations

import math
import socket

import pytest

from fuzz_packets import VALID_STEP0, FuzzGenerator
from introspection.replay import replay_log
from introspection.station import Station
from introspection.tlog import TlogWriter
from protocol.decision import I_NORTH, Decision
from protocol.mavlink import STATION_SYSID, connect, mavlink as M, new_codec
from xdrone.scenario.processes import free_udp_port


def decision_message(data: list[float]):
    codec = new_codec(253, 191)
    buf = M.MAVLink_debug_float_array_message(0, b"xrl", 0, data).pack(codec)
    return new_codec().parse_buffer(buf)[0]


def test_the_station_counts_a_corrupt_decision_instead_of_explaining_it():
    data = Decision(step=9, action=1, q=(1.0, 2.0, 3.0, 4.0), r_max=100.0).to_floats()
    data[I_NORTH] = math.nan
    explained, warnings = [], []
    station = Station([], None, on_explanation=explained.append, on_warning=warnings.append)
    station.handle(decision_message(data))
    assert station.bad_decisions == 1 and station.decisions == 0 and not explained
    assert "north" in warnings[0]


def test_the_station_does_not_keep_a_message_per_decision_or_unknown_id():
    """pymavlink kept the last message of every instance (a decision's array_id is its step) and of every
    unknown id: memory any sender could grow at will (3.6 KiB a decision in a soak)."""
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}")
    gen = FuzzGenerator(seed=8)
    station = Station([conn], None, on_warning=lambda text: None)
    codec = new_codec(253, 191)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for step in range(600):
            sock.sendto(bytes(gen.valid_decision(step).encode().pack(codec)), ("127.0.0.1", port))
            unknown = bytearray(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(codec))
            unknown[7:10] = (30000 + step).to_bytes(3, "little")
            sock.sendto(bytes(unknown), ("127.0.0.1", port))
            if step % 50 == 49:
                while station.poll(0.01):
                    pass
        while station.poll(0.05):
            pass
    try:
        assert station.decisions >= 550
        kept = sum(len(state.messages) for state in conn.sysid_state.values())
        assert kept < 10, kept
    finally:
        conn.close()


def drain(station: Station) -> None:
    """Let the station read everything that has arrived (two empty polls in a row)."""
    empty = 0
    while empty < 2:
        empty = empty + 1 if station.poll(0.01) == 0 else 0


@pytest.mark.slow
def test_fuzzed_station_explains_only_valid_decisions(tmp_path):
    gen = FuzzGenerator(seed=99, target_system=STATION_SYSID)
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}")
    warnings: list[str] = []
    steps: list[int] = []
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        with TlogWriter(tmp_path / "fuzz.tlog") as tlog:
            station = Station([conn], tlog, on_explanation=lambda e: steps.append(e.decision.step),
                              on_warning=warnings.append)
            for i, (_kind, pkt) in enumerate(gen.packets(4000)):
                sock.sendto(pkt, ("127.0.0.1", port))
                if i % 50 == 49:
                    drain(station)
            drain(station)
    finally:
        sock.close()
        conn.close()
    valid, corrupt = gen.counts["decision"], gen.counts["corrupt_decision"]
    assert valid > 200 and corrupt > 300
    assert all(s >= VALID_STEP0 for s in steps) and len(set(steps)) == len(steps)  # never a corrupt one
    # a decision right after a frame that claims more bytes than it has can be swallowed by it; the rest arrive
    assert station.decisions >= 0.9 * valid and station.bad_decisions >= 0.9 * corrupt
    assert station.bad_decisions <= corrupt
    assert not [w for w in warnings if w.startswith("error handling")], warnings[:3]
    replay = replay_log(tmp_path / "fuzz.tlog")  # the replay refuses the same decisions
    assert [e.decision.step for e in replay.explanations] == steps
    assert len(replay.invalid_decisions) == station.bad_decisions
