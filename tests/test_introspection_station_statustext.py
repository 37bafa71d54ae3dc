"""STATUSTEXT chunking (MAVLink 2 id / chunk_seq) and reassembly, through real packed bytes."""

from __future__ import annotations

import pytest

from protocol.mavlink import mavlink
from protocol.statustext import Reassembler, TextIds, split_text


def _parse(msgs, sysid=252, compid=190):
    sender = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    buf = b"".join(m.pack(sender) for m in msgs)
    parser = mavlink.MAVLink(None)
    return parser.parse_buffer(buf) or []


def _messages(text, text_id):
    return [mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, c, i, s) for c, i, s in split_text(text, text_id)]


def test_short_text_goes_alone_with_id_zero():
    assert split_text("#1 Left 97% > right 88%", 5) == [(b"#1 Left 97% > right 88%", 0, 0)]
    assert split_text("x" * 50, 5) == [(b"x" * 50, 0, 0)]


@pytest.mark.parametrize("length, chunks", [(51, 2), (99, 2), (100, 3), (149, 3), (150, 4)])
def test_long_text_chunks_and_terminating_chunk(length, chunks):
    text = "".join(chr(ord("a") + i % 26) for i in range(length))
    parts = split_text(text, 7)
    assert len(parts) == chunks
    assert [seq for _, _, seq in parts] == list(range(chunks))
    assert {i for _, i, _ in parts} == {7}
    assert all(len(c) == 50 for c, _, _ in parts[:-1]) and len(parts[-1][0]) < 50
    assert b"".join(c for c, _, _ in parts).decode() == text


@pytest.mark.parametrize("length", [51, 100, 137, 150])
def test_reassembly_of_real_packets(length):
    text = "".join(chr(ord("A") + i % 26) for i in range(length))
    ra = Reassembler()
    out = [ra.add(m) for m in _parse(_messages(text, 9))]
    assert out[:-1] == [None] * (len(out) - 1)
    assert out[-1].text == text and out[-1].complete and out[-1].sysid == 252


def test_texts_from_two_senders_with_the_same_id_do_not_mix():
    a, b = "A" * 120, "B" * 70
    ma, mb = _parse(_messages(a, 1), sysid=252), _parse(_messages(b, 1), sysid=1)
    ra = Reassembler()
    got = [ra.add(m) for m in (ma[0], mb[0], ma[1], mb[1], ma[2])]
    assert [g.text for g in got if g] == [b, a]


def test_missing_chunk_is_reported_incomplete():
    msgs = _parse(_messages("C" * 120, 3))
    ra = Reassembler()
    assert ra.add(msgs[0]) is None
    last = ra.add(msgs[2])
    assert not last.complete and last.text == "C" * 70
    assert ra.add(_parse(_messages("D" * 60, 4))[0]) is None
    assert [t.text for t in ra.flush()] == ["D" * 50] and ra.flush() == []


def test_text_ids_never_zero_and_wrap():
    ids = TextIds()
    assert [ids.next() for _ in range(3)] == [1, 2, 3]
    ids._last = 0xFFFF
    assert ids.next() == 1
    with pytest.raises(ValueError):
        split_text("x" * 60, 0)


def test_one_statustext_messages_for_the_vehicle_and_the_station():
    from autopilot.mavlink.statustext import StatustextChunker
    from protocol.statustext import statustext_messages

    ids = TextIds()
    short = statustext_messages("#3 Left 97% > right 88%", ids)
    assert [(m.text, m.id, m.chunk_seq, m.severity) for m in short] == [("#3 Left 97% > right 88%", 0, 0, 6)]
    long_text = "Step 3: " + "x" * 120
    station = statustext_messages(long_text, ids, mavlink.MAV_SEVERITY_WARNING)
    vehicle = StatustextChunker().messages(mavlink.MAV_SEVERITY_WARNING, long_text)
    fields = [[(m.text, m.id, m.chunk_seq, m.severity) for m in msgs] for msgs in (station, vehicle)]
    assert fields[0] == fields[1] and [f[1] for f in fields[0]] == [1, 1, 1]  # a short text used no id
    assert "".join(t.text for t in _parse(station)) == long_text
