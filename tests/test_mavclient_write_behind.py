"""The pilot's sends between two reads, gathered into one datagram (mavclient/write_behind.py)."""

from __future__ import annotations

import threading

from mavclient.write_behind import WriteBehind


class Conn:
    """Stands in for a pymavlink connection: records each datagram written."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def write(self, buf) -> None:
        self.sent.append(bytes(buf))


def test_off_it_writes_at_once_and_on_it_gathers_until_flushed():
    conn = Conn()
    wb = WriteBehind(conn)
    conn.write(b"a")
    assert conn.sent == [b"a"]
    wb.on = True
    conn.write(b"bb")
    conn.write(b"ccc")
    assert conn.sent == [b"a"]
    wb.flush()
    assert conn.sent == [b"a", b"bbccc"]
    wb.flush()  # nothing gathered: nothing sent
    assert conn.sent == [b"a", b"bbccc"]
    conn.write(b"d")
    wb.stop()  # sends what it holds, then writes at once
    conn.write(b"e")
    assert conn.sent == [b"a", b"bbccc", b"d", b"e"]


def test_another_thread_writes_at_once_after_what_was_gathered_and_a_full_datagram_goes_before_the_next():
    conn = Conn()
    wb = WriteBehind(conn, limit=5)
    wb.on = True
    conn.write(b"123")
    other = threading.Thread(target=conn.write, args=(b"heartbeat",))  # the heartbeat thread: never held back
    other.start()
    other.join()
    assert conn.sent == [b"123", b"heartbeat"]  # packed first, sent first
    conn.write(b"45")
    conn.write(b"6789")  # would make 2 + 4 bytes: the 2 held go first
    assert conn.sent == [b"123", b"heartbeat", b"45"]
    wb.flush()
    assert conn.sent == [b"123", b"heartbeat", b"45", b"6789"]


def test_a_signed_receiver_takes_every_frame_when_the_heartbeat_thread_sends_between_gathered_ones():
    """MAVLink 2 signing: a receiver drops a frame whose timestamp is older than the last one of its stream. A frame
    gathered (signed) before a heartbeat from another thread must not reach the wire after it."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    key = bytes(range(32))
    conn = Conn()
    sender = mavlink.MAVLink(conn, srcSystem=255, srcComponent=190)
    sender.signing.secret_key, sender.signing.sign_outgoing, sender.signing.link_id = key, True, 1
    wb = WriteBehind(conn)
    wb.on = True
    for i in range(5):
        sender.named_value_int_send(i, b"step", i)  # gathered by the owner thread
        beat = threading.Thread(target=sender.heartbeat_send, args=(6, 8, 0, 0, 4))
        beat.start()
        beat.join()
    wb.flush()
    receiver = mavlink.MAVLink(None)
    receiver.signing.secret_key = key
    receiver.robust_parsing = True
    got = [m.get_type() for datagram in conn.sent for m in (receiver.parse_buffer(datagram) or [])]
    assert got.count("NAMED_VALUE_INT") == 5 and got.count("HEARTBEAT") == 5, got
    assert "BAD_DATA" not in got
