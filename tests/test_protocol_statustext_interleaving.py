"""STATUSTEXT reassembly when the vehicle (1/1) and the station (1/190) share system id 1 and their chunks interleave,
and when a chunked text is cut short and its id comes round again."""

from __future__ import annotations

import pytest

from protocol.mavlink import STATION_COMPID, VEHICLE_COMPID, VEHICLE_SYSID, mavlink
from protocol.statustext import Reassembler, TextIds, statustext_messages


def _wire(msgs, sysid: int, compid: int) -> list:
    """Pack as `sysid`/`compid` would and parse back, so sender ids come from real MAVLink 2 headers."""
    sender = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return mavlink.MAVLink(None).parse_buffer(b"".join(m.pack(sender) for m in msgs)) or []


def _text(letter: str, n: int) -> str:
    return "".join(chr(ord(letter) + i % 7) for i in range(n))


def _interleave(*streams: list) -> list:
    out, i = [], 0
    while any(i < len(s) for s in streams):
        out += [s[i] for s in streams if i < len(s)]
        i += 1
    return out


@pytest.mark.parametrize("station_len, vehicle_len", [(120, 70), (120, 120), (150, 51), (60, 140)])
def test_vehicle_and_station_texts_in_one_system_interleave_chunk_by_chunk(station_len, vehicle_len):
    # Each component numbers its own texts from 1, so both send id 1: only the component id tells them apart.
    station_text, vehicle_text = _text("a", station_len), _text("A", vehicle_len)
    station = _wire(statustext_messages(station_text, TextIds()), VEHICLE_SYSID, STATION_COMPID)
    vehicle = _wire(statustext_messages(vehicle_text, TextIds()), VEHICLE_SYSID, VEHICLE_COMPID)
    assert {m.id for m in station} == {m.id for m in vehicle} == {1}
    ra = Reassembler()
    whole = [t for t in (ra.add(m) for m in _interleave(station, vehicle)) if t is not None]
    got = {(t.sysid, t.compid): t for t in whole}
    assert len(whole) == 2 and ra.flush() == []
    assert got[(VEHICLE_SYSID, STATION_COMPID)].text == station_text and got[(VEHICLE_SYSID, STATION_COMPID)].complete
    assert got[(VEHICLE_SYSID, VEHICLE_COMPID)].text == vehicle_text and got[(VEHICLE_SYSID, VEHICLE_COMPID)].complete


def test_station_text_survives_a_short_vehicle_text_in_the_middle():
    station_text = _text("a", 120)
    station = _wire(statustext_messages(station_text, TextIds()), VEHICLE_SYSID, STATION_COMPID)
    vehicle = _wire(statustext_messages("Fence: target outside", TextIds()), VEHICLE_SYSID, VEHICLE_COMPID)
    ra = Reassembler()
    got = [ra.add(m) for m in (station[0], vehicle[0], station[1], station[2])]
    assert got[1].text == "Fence: target outside" and got[1].compid == VEHICLE_COMPID
    assert got[3].text == station_text and got[3].complete and len(got[3].text) == 120


@pytest.mark.parametrize("old_len, new_len", [(160, 70), (160, 120), (200, 51)])
def test_a_new_text_on_a_reused_id_starts_over(old_len, new_len):
    # A text whose last chunk was lost stays pending; 65535 texts later its id comes round again.
    ids = TextIds()
    old = _wire(statustext_messages(_text("o", old_len), ids), VEHICLE_SYSID, STATION_COMPID)
    for _ in range(0xFFFF - 1):
        ids.next()
    new_text = _text("n", new_len)
    new = _wire(statustext_messages(new_text, ids), VEHICLE_SYSID, STATION_COMPID)
    assert old[0].id == new[0].id == 1 and len(old) > len(new)
    ra = Reassembler()
    assert all(ra.add(m) is None for m in old[:-1])  # the old text's last chunk never arrives
    got = [ra.add(m) for m in new]
    assert got[:-1] == [None] * (len(new) - 1)
    assert got[-1].text == new_text and got[-1].complete  # nothing of the old text leaks in
    assert ra.flush() == []


def test_reused_id_after_a_lost_first_chunk_keeps_the_new_text():
    ids = TextIds()
    old = _wire(statustext_messages(_text("o", 140), ids), VEHICLE_SYSID, VEHICLE_COMPID)
    for _ in range(0xFFFF - 1):
        ids.next()
    new_text = _text("n", 90)
    new = _wire(statustext_messages(new_text, ids), VEHICLE_SYSID, VEHICLE_COMPID)
    ra = Reassembler()
    ra.add(old[0])
    ra.add(old[1])
    got = [ra.add(m) for m in new]
    assert got[-1].text == new_text and got[-1].complete
