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


def test_another_thread_writes_at_once_and_a_full_datagram_goes_before_the_next():
    conn = Conn()
    wb = WriteBehind(conn, limit=5)
    wb.on = True
    conn.write(b"123")
    other = threading.Thread(target=conn.write, args=(b"heartbeat",))  # the heartbeat thread: never held back
    other.start()
    other.join()
    assert conn.sent == [b"heartbeat"]
    conn.write(b"456")  # would make 6 bytes: the 3 held go first
    assert conn.sent == [b"heartbeat", b"123"]
    wb.flush()
    assert conn.sent == [b"heartbeat", b"123", b"456"]
