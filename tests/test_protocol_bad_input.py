"""Bad input at the protocol layer: corrupt decisions, lying or split datagrams, short frames in a tlog.

Each test fails without its fix (docs/faults/fuzz.md):
1. corrupt decisions (NaN position, negative cells, a previous action of 7 ...) are refused by the decoder
   itself, `protocol.decision.check_ranges`;
2. pymavlink parses UDP as a byte stream, so a truncated datagram would swallow the next one (one valid
   decision in three lost behind garbage): `protocol.mavlink.parse_datagram` parses each datagram alone;
3. pymavlink's tlog reader lost the record after a short MAVLink 1 frame: `protocol.mavlink.TlogReader`.
"""

from __future__ import annotations

import math
import struct

import pytest

from fuzz_packets import CORRUPTIONS, FuzzGenerator
from introspection.replay import iter_log
from protocol.decision import I_EAST, I_NORTH, I_PREV, I_RANGE, I_RO_STEPS, I_X, Decision
from protocol.mavlink import mavlink as M, new_codec, open_log, parse_datagram


def decision_message(data: list[float]):
    codec = new_codec(253, 191)
    buf = M.MAVLink_debug_float_array_message(0, b"xrl", 0, data).pack(codec)
    return new_codec().parse_buffer(buf)[0]


def test_every_corruption_of_the_interface_is_refused_and_valid_decisions_pass():
    gen = FuzzGenerator(seed=3)
    for _ in range(300):
        Decision.from_message(decision_message(gen.valid_decision(5).to_floats()))  # no ValueError
    for where, values in CORRUPTIONS:
        for value in values:
            data = gen.valid_decision(5).to_floats()
            index = where.start if isinstance(where, slice) else where
            data[index] = value
            with pytest.raises(ValueError):
                Decision.from_message(decision_message(data))


@pytest.mark.parametrize("index, value", [(I_NORTH, math.nan), (I_EAST, math.inf), (I_RANGE, -1.0), (I_X, -3.0),
                                          (I_PREV, 7.0)])
def test_the_decoder_itself_refuses_what_the_interface_forbids(index, value):
    data = Decision(step=1, action=0, q=(1.0, 2.0, 3.0, 4.0), r_max=100.0, x_cell=2, y_cell=2).to_floats()
    data[index] = value
    with pytest.raises(ValueError):  # which the station would explain
        Decision.from_floats(data)


def test_expected_steps_below_minus_one_are_refused():
    gen = FuzzGenerator(seed=4)
    d = gen.valid_decision(1)
    while not d.estimates.flags & 1:
        d = gen.valid_decision(1)
    data = d.to_floats()
    data[I_RO_STEPS.start] = -2.0  # the decoder read any negative as "none"; the interface says -1
    with pytest.raises(ValueError, match="expected steps"):
        Decision.from_floats(data)


def frames(n: int) -> list[bytes]:
    codec = new_codec(9, 9)
    return [bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(codec)) for _ in range(n)]


def test_a_truncated_datagram_does_not_swallow_the_next():
    good = frames(3)
    parser = new_codec()
    lying = bytearray(good[0])
    lying[1] = 200  # claims 200 bytes of payload
    assert parse_datagram(parser, bytes(lying)) == []
    got = parse_datagram(parser, good[1])
    assert [m.get_type() for m in got] == ["BAD_DATA", "HEARTBEAT"]
    assert [m.get_type() for m in parse_datagram(parser, good[2][:7])] == []  # cut short
    assert [m.get_type() for m in parse_datagram(parser, good[0] + good[1])] == ["BAD_DATA", "HEARTBEAT", "HEARTBEAT"]
    # pymavlink alone: the lying frame eats the next datagram
    stream = new_codec()
    stream.robust_parsing = True
    assert not [m for m in (stream.parse_buffer(bytes(lying)) or []) + (stream.parse_buffer(good[1]) or [])
                if m.get_type() == "HEARTBEAT"]


def test_a_frame_split_across_datagrams_still_arrives():
    parser = new_codec()
    buf = frames(1)[0]
    assert parse_datagram(parser, buf[:5]) == []
    assert [m.get_type() for m in parse_datagram(parser, buf[5:])] == ["HEARTBEAT"]


def test_a_short_mavlink1_frame_in_a_tlog_does_not_cost_the_next_record(tmp_path):
    short = bytes(M.MAVLink_mission_clear_all_message(1, 1, 0).pack(new_codec(9, 9), force_mavlink1=True))
    assert len(short) < 12
    path = tmp_path / "short.tlog"
    with open(path, "wb") as f:
        for i, frame in enumerate([frames(1)[0], short, frames(1)[0], short, frames(1)[0]]):
            f.write(struct.pack(">Q", 1_700_000_000_000_000 + i) + frame)
    got = [m.get_type() for m in iter_log(path)]
    assert got == ["HEARTBEAT", "MISSION_CLEAR_ALL", "HEARTBEAT", "MISSION_CLEAR_ALL", "HEARTBEAT"]
    conn = open_log(path)
    try:
        assert conn.recv_msg().get_type() == "HEARTBEAT"
    finally:
        conn.close()


def test_the_generator_is_seeded():
    a = [buf for _kind, buf in FuzzGenerator(seed=11).packets(300)]
    b = [buf for _kind, buf in FuzzGenerator(seed=11).packets(300)]
    assert a == b and a != [buf for _kind, buf in FuzzGenerator(seed=12).packets(300)]
