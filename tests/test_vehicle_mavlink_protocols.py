"""Unit tests of the endpoint's protocol pieces: chunking, streams, missions, params, FTP."""

from __future__ import annotations

import math
import struct

import pytest

from autopilot.mavlink import ftp
from autopilot.mavlink.dialect import mavlink as M, new_codec
from autopilot.mavlink.mission_protocol import MAX_RESENDS, MissionProtocol, item_problem
from autopilot.mission_items import MissionItem
from autopilot.mavlink.param_protocol import ParamProtocol
from autopilot.mavlink.statustext import StatustextChunker
from protocol.statustext import Reassembler
from autopilot.mavlink.streams import StreamSchedule
from autopilot.params import ParamTable


def roundtrip(msg, system=255, component=190):
    """Pack and parse a message, as it would arrive from a peer."""
    enc = new_codec(system, component)
    out = new_codec().parse_buffer(msg.pack(enc))
    assert out and len(out) == 1
    return out[0]


# ---------------------------------------------------------------- statustext
@pytest.mark.parametrize("length,chunks", [(1, 1), (50, 1), (51, 2), (99, 2), (100, 3), (149, 3), (150, 4)])
def test_statustext_chunk_counts(length, chunks):
    text = "".join(chr(ord("a") + i % 26) for i in range(length))
    msgs = StatustextChunker().messages(M.MAV_SEVERITY_INFO, text)
    assert len(msgs) == chunks
    if chunks == 1:
        assert msgs[0].id == 0
    else:
        assert len({m.id for m in msgs}) == 1 and msgs[0].id != 0
        assert [m.chunk_seq for m in msgs] == list(range(chunks))
    asm = Reassembler()
    results = [asm.add(roundtrip(m, 1, 1)) for m in msgs]
    assert results[:-1] == [None] * (chunks - 1)
    assert results[-1].text == text and results[-1].complete


def test_statustext_ids_increase_and_skip_zero():
    ch = StatustextChunker()
    ch._ids._last = 0xFFFE
    ids = [ch.messages(6, "x" * 60)[0].id for _ in range(3)]
    assert ids == [0xFFFF, 1, 2]


def test_statustext_non_ascii_and_long_text():
    msgs = StatustextChunker().messages(6, "é" * 1000)
    assert sum(len(m.text) for m in msgs) == 250


# ---------------------------------------------------------------- streams
def test_streams_sim_time_rates_and_wall_cap():
    s = StreamSchedule({1: 10.0, 2: 1.0}, wall_cap_hz=0)
    sent = {1: 0, 2: 0}
    for i in range(1000):  # 10 s of sim time at 100 Hz ticks
        for mid in s.due(i * 0.01, 0.0):
            sent[mid] += 1
    assert sent[1] == pytest.approx(100, abs=2) and sent[2] == pytest.approx(10, abs=1)

    capped = StreamSchedule({1: 10.0}, wall_cap_hz=5.0)
    n = sum(len(capped.due(i * 0.01, i * 0.001)) for i in range(1000))  # 1 s wall, 10 s sim
    assert n <= 6


def test_streams_set_interval_and_data_stream():
    s = StreamSchedule()
    lp = M.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    assert s.set_interval_us(lp, 50000) and s.interval_us(lp) == 50000
    assert s.set_interval_us(lp, -1) and s.interval_us(lp) == -1
    assert s.set_interval_us(lp, 0) and s.interval_us(lp) == 100000
    assert not s.set_interval_us(9999, 1000)
    assert not s.set_interval_us(lp, float("nan"))
    s.request_data_stream(M.MAV_DATA_STREAM_ALL, 4, True)
    assert s.interval_us(lp) == 250000 and s.interval_us(M.MAVLINK_MSG_ID_ATTITUDE) == 250000
    s.request_data_stream(M.MAV_DATA_STREAM_POSITION, 0, False)
    assert s.interval_us(lp) == -1
    assert s.interval_us(M.MAVLINK_MSG_ID_HEARTBEAT) == 1000000  # not in any group


# ---------------------------------------------------------------- missions
class Store:
    def __init__(self):
        self.stored: list[MissionItem] = [MissionItem(seq=0, frame=0, command=16, x=-35.0, y=149.0, z=500.0)]
        self.current = 0

    def items(self):
        return list(self.stored)

    def replace(self, items):
        if any(i.command == 999 for i in items):
            return M.MAV_MISSION_UNSUPPORTED, "command 999 is not supported"
        self.stored = list(items)
        return M.MAV_MISSION_ACCEPTED, None

    def clear(self):
        self.stored = self.stored[:1]

    def set_current(self, seq):
        if not 0 <= seq < len(self.stored):
            return f"no item {seq}"
        self.current = seq
        return None


class Harness:
    def __init__(self):
        self.now = 0.0
        self.out: list = []
        self.texts: list = []
        self.store = Store()
        self.proto = MissionProtocol(self.store, lambda m, p=None: self.out.append(m),
                                     lambda sev, text, peer=None: self.texts.append(text), clock=lambda: self.now)
        self.peer = object()

    def feed(self, msg):
        assert self.proto.handle(self.peer, roundtrip(msg))

    def pop(self):
        out, self.out = self.out, []
        return out


def item_int(seq, lat=-35.0, lon=149.0, alt=10.0, cmd=M.MAV_CMD_NAV_WAYPOINT):
    return M.MAVLink_mission_item_int_message(1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1,
                                              0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), alt)


def test_mission_upload_download_roundtrip():
    h = Harness()
    h.feed(M.MAVLink_mission_count_message(1, 1, 3))
    for seq in range(3):
        (req,) = h.pop()
        assert req.get_type() == "MISSION_REQUEST" and req.seq == seq and req.target_system == 255
        h.feed(item_int(seq, lat=-35.0 + seq * 1e-5))
    (ack,) = h.pop()
    assert ack.get_type() == "MISSION_ACK" and ack.type == M.MAV_MISSION_ACCEPTED
    assert len(h.store.stored) == 3 and h.store.stored[2].x == pytest.approx(-35.0 + 2e-5)

    h.feed(M.MAVLink_mission_request_list_message(1, 1))
    (count,) = h.pop()
    assert count.count == 3
    h.feed(M.MAVLink_mission_request_int_message(1, 1, 2))
    (it,) = h.pop()
    assert it.get_type() == "MISSION_ITEM_INT" and it.x == int((-35.0 + 2e-5) * 1e7)
    h.feed(M.MAVLink_mission_request_message(1, 1, 1))
    (it,) = h.pop()
    assert it.get_type() == "MISSION_ITEM" and it.x == pytest.approx(-35.0 + 1e-5)
    h.feed(M.MAVLink_mission_request_int_message(1, 1, 7))
    assert h.pop()[0].type == M.MAV_MISSION_INVALID_SEQUENCE


def test_mission_deprecated_items_and_resend_and_timeout():
    h = Harness()
    h.feed(M.MAVLink_mission_count_message(1, 1, 2))
    h.pop()
    h.feed(M.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, -35.0, 149.0, 0.0))
    assert h.pop()[0].seq == 1
    h.now += 1.5  # wall-clock: resend
    h.proto.service()
    assert h.pop()[0].seq == 1
    h.feed(M.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, -35.0, 149.0, 0.0))  # duplicate
    assert h.pop() == []
    for _ in range(MAX_RESENDS):
        h.now += 1.5
        h.proto.service()
    h.now += 1.5
    h.proto.service()
    out = h.pop()
    assert out[-1].get_type() == "MISSION_ACK" and out[-1].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert any("timed out" in t for t in h.texts)
    assert h.proto.upload is None


def test_mission_bad_items_refused():
    h = Harness()
    h.feed(M.MAVLink_mission_count_message(1, 1, 2))
    h.pop()
    h.feed(item_int(0))
    h.pop()
    bad = M.MAVLink_mission_item_message(1, 1, 1, 3, 16, 0, 1, 0, 0, 0, 0, float("nan"), 149.0, 10.0)
    h.feed(bad)
    (ack,) = h.pop()
    assert ack.type == M.MAV_MISSION_INVALID and "finite" in h.texts[-1]
    # the vehicle refuses a command it cannot fly
    h.feed(M.MAVLink_mission_count_message(1, 1, 2))
    h.pop()
    h.feed(item_int(0))
    h.pop()
    h.feed(item_int(1, cmd=999))
    assert h.pop()[0].type == M.MAV_MISSION_UNSUPPORTED and "999" in h.texts[-1]
    assert len(h.store.stored) == 1


def test_mission_clear_fence_type_and_set_current():
    h = Harness()
    h.feed(M.MAVLink_mission_count_message(1, 1, 3, M.MAV_MISSION_TYPE_FENCE))
    assert h.pop()[0].type == M.MAV_MISSION_UNSUPPORTED
    h.feed(M.MAVLink_mission_request_list_message(1, 1, M.MAV_MISSION_TYPE_RALLY))
    assert h.pop()[0].count == 0
    h.feed(M.MAVLink_mission_clear_all_message(1, 1))
    assert h.pop()[0].type == M.MAV_MISSION_ACCEPTED
    h.feed(M.MAVLink_mission_set_current_message(1, 1, 5))
    assert "no item 5" in h.texts[-1]
    h.feed(M.MAVLink_mission_count_message(1, 1, 0))
    assert h.pop()[0].type == M.MAV_MISSION_ACCEPTED


# ---------------------------------------------------------------- params
def make_params():
    out, texts = [], []
    table = ParamTable()
    proto = ParamProtocol(table, lambda m, p=None: out.append((m, p)), lambda s, t, p=None: texts.append(t))
    return table, proto, out, texts


def test_param_list_read_set():
    table, proto, out, texts = make_params()
    peer = object()
    proto.handle(peer, roundtrip(M.MAVLink_param_request_list_message(1, 1)))
    for _ in range(100):
        proto.service()
    names = [m.param_id for m, p in out]
    assert names == table.names() and all(p is peer for _, p in out)
    assert {m.param_count for m, _ in out} == {len(table)}
    out.clear()
    proto.handle(peer, roundtrip(M.MAVLink_param_request_read_message(1, 1, b"FENCE_ALT_MAX", -1)))
    proto.handle(peer, roundtrip(M.MAVLink_param_request_read_message(1, 1, b"", 0)))
    assert [m.param_id for m, _ in out] == ["FENCE_ALT_MAX", table.names()[0]]
    out.clear()
    proto.handle(peer, roundtrip(M.MAVLink_param_set_message(1, 1, b"FENCE_ALT_MAX", 25.0, 9)))
    (m, p), = out
    assert m.param_value == 25.0 and p is None and table.get("FENCE_ALT_MAX") == 25.0


@pytest.mark.parametrize("value", [5000.0, float("nan"), float("inf"), -1.0])
def test_param_set_refused_echoes_unchanged(value):
    table, proto, out, texts = make_params()
    before = table.get("FENCE_ALT_MAX")
    proto.handle(object(), roundtrip(M.MAVLink_param_set_message(1, 1, b"FENCE_ALT_MAX", value, 9)))
    (m, p), = out
    assert m.param_value == before and table.get("FENCE_ALT_MAX") == before
    assert texts and texts[-1].startswith("Param: ")


def test_param_unknown_name_and_index():
    table, proto, out, texts = make_params()
    proto.handle(object(), roundtrip(M.MAVLink_param_request_read_message(1, 1, b"NOPE", -1)))
    proto.handle(object(), roundtrip(M.MAVLink_param_request_read_message(1, 1, b"", 9999)))
    proto.handle(object(), roundtrip(M.MAVLink_param_set_message(1, 1, b"NOPE", 1.0, 9)))
    assert out == [] and len(texts) == 3


def test_int_params_carry_int_type():
    table, proto, out, _ = make_params()
    assert proto.value_msg("FENCE_ENABLE").param_type == M.MAV_PARAM_TYPE_INT32
    assert proto.value_msg("FENCE_ALT_MAX").param_type == M.MAV_PARAM_TYPE_REAL32


# ---------------------------------------------------------------- ftp
def test_ftp_open_gets_nak():
    payload = struct.pack("<HBBBBBBI", 7, 0, ftp.OP_OPEN_FILE_RO, 0, 0, 0, 0, 0) + b"@PARAM/param.pck"
    req = roundtrip(M.MAVLink_file_transfer_protocol_message(0, 1, 1, list(payload.ljust(251, b"\0"))))
    rep = ftp.reply(req)
    body = bytes(rep.payload)
    seq, session, opcode, size, req_op = struct.unpack_from("<HBBBB", body)
    assert (seq, opcode, size, req_op, body[12]) == (8, ftp.OP_NAK, 1, ftp.OP_OPEN_FILE_RO, ftp.ERR_FILE_NOT_FOUND)
    assert rep.target_system == 255 and rep.target_component == 190
    again = roundtrip(rep, 1, 1)
    assert ftp.reply(again) is None  # a NAK is never answered


def test_wire_item_problem():
    assert item_problem(MissionItem(seq=1, frame=3, command=16, x=91.0, y=0.0))
    assert item_problem(MissionItem(seq=1, frame=3, command=16, x=0.0, y=0.0, z=math.inf))
    assert item_problem(MissionItem(seq=1, frame=3, command=16, param1=float("nan"), x=1.0, y=2.0)) is None


def test_partial_lists_are_refused():
    h = Harness()
    h.feed(M.MAVLink_mission_write_partial_list_message(1, 1, 1, 2))
    assert h.pop()[0].type == M.MAV_MISSION_UNSUPPORTED and "partial" in h.texts[-1]
