"""Links and routing over real sockets on 127.0.0.1."""

from __future__ import annotations

import os
import socket
import time

import pytest

from autopilot.mavlink.dialect import mavlink as M, new_codec
from autopilot.mavlink.links import open_link
from autopilot.mavlink.router import Router
from mavlink_support import free_tcp_port
from xdrone.scenario.processes import free_udp_port, free_udp_ports


class Client:
    """A UDP client with its own MAVLink codec."""

    def __init__(self, port, system=255, component=190):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.dest = ("127.0.0.1", port)
        self.codec = new_codec(system, component)
        self.parser = new_codec()

    def send(self, msg):
        self.sock.sendto(msg.pack(self.codec), self.dest)
        self.codec.seq = (self.codec.seq + 1) & 0xFF

    def recv_all(self, wait=0.2):
        out, end = [], time.monotonic() + wait
        while time.monotonic() < end:
            try:
                data = self.sock.recv(65535)
            except socket.timeout:
                continue
            out += [m for m in self.parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
        return out

    def close(self):
        self.sock.close()


def pump(links, router, seconds=0.2):
    """Run the link side: poll, parse, learn, forward."""
    got = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for link in links:
            for peer, data in link.poll():
                for msg in peer.parse(data):
                    if msg.get_type() in ("BAD_DATA", "UNKNOWN"):
                        continue
                    router.learn(peer, msg)
                    router.forward(peer, msg)
                    got.append((peer, msg))
        time.sleep(0.002)
    return got


def hb():
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def test_udpin_serves_several_peers_and_routes_between_links():
    p1, p2 = free_udp_ports(2)
    a = open_link(f"udpin:127.0.0.1:{p1}")
    b = open_link(f"udpin:127.0.0.1:{p2}")
    router = Router([a, b])
    c1, c2, c3 = Client(p1, 253, 191), Client(p1, 252, 190), Client(p2, 255, 0)
    try:
        for c in (c1, c2, c3):
            c.send(hb())
        pump([a, b], router)
        assert len(a.peers) == 2 and len(b.peers) == 1
        for c in (c1, c2, c3):
            c.recv_all(0.05)  # drain the forwarded heartbeats
        # the pilot's decision reaches the station on the same link and MAVProxy on the other
        c1.send(M.MAVLink_debug_float_array_message(123, b"xrl", 1, [1.0] * 58))
        pump([a, b], router)
        assert [m.get_type() for m in c2.recv_all()] == ["DEBUG_FLOAT_ARRAY"]
        assert [m.get_type() for m in c3.recv_all()] == ["DEBUG_FLOAT_ARRAY"]
        assert c1.recv_all() == []  # never echoed to the sender
        # a message for the vehicle alone is not forwarded
        c3.send(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        pump([a, b], router)
        assert c1.recv_all() == [] and c2.recv_all() == []
        # a component of the vehicle's own system heard on a peer (a mission's station, 1/190): a command to it
        # goes to that peer alone and is not the autopilot's
        station = Client(p1, 1, 190)
        try:
            station.send(hb())
            pump([a, b], router)
            for c in (c1, c2, c3):
                c.recv_all(0.05)
            ask = M.MAVLink_command_long_message(1, 190, 31011, 0, 2, 1, 0, 0, 0, 0, 0)
            assert not router.for_us(ask) and router.for_us(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
            c3.send(ask)
            pump([a, b], router)
            assert [m.get_type() for m in station.recv_all()] == ["COMMAND_LONG"]
            assert c1.recv_all() == [] and c2.recv_all() == []
        finally:
            station.close()
        # a message for a known other system goes only where that system lives
        c3.send(M.MAVLink_param_request_list_message(253, 191))
        pump([a, b], router)
        assert [m.get_type() for m in c1.recv_all()] == ["PARAM_REQUEST_LIST"]
        assert c2.recv_all() == []
        # the vehicle's own messages go to all peers, with a per-link gap-free sequence
        for _ in range(3):
            a.send_all(a.pack(M.MAVLink_system_time_message(0, 5)))
        seqs = [m.get_seq() for m in c1.recv_all()]
        assert seqs == [0, 1, 2]
    finally:
        for c in (c1, c2, c3):
            c.close()
        a.close()
        b.close()


def test_garbage_does_not_break_the_link():
    p = free_udp_port()
    a = open_link(f"udpin:127.0.0.1:{p}")
    router = Router([a])
    bad, good = Client(p), Client(p, 252, 190)
    try:
        for _ in range(200):
            bad.sock.sendto(os.urandom(40), bad.dest)
        buf = bytearray(hb().pack(bad.codec))
        buf[-1] ^= 0xFF  # bad CRC
        bad.sock.sendto(bytes(buf), bad.dest)
        good.send(hb())
        got = pump([a], router, 0.3)
        assert any(m.get_srcSystem() == 252 for _, m in got)
        assert not any(m.get_srcSystem() == 255 and m.get_type() == "HEARTBEAT" for _, m in got)
    finally:
        bad.close()
        good.close()
        a.close()


def test_udpout_and_tcp_links():
    # udpout: the vehicle sends to a listening client
    lp = free_udp_port()
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", lp))
    listener.settimeout(1.0)
    out = open_link(f"udpout:127.0.0.1:{lp}")
    try:
        out.send_all(out.pack(hb()))
        data, addr = listener.recvfrom(1000)
        assert new_codec().parse_buffer(data)[0].get_type() == "HEARTBEAT"
        listener.sendto(hb().pack(new_codec(200, 1)), addr)
        time.sleep(0.05)
        (peer, raw), = out.poll()
        assert peer.parse(raw)[0].get_srcSystem() == 200
    finally:
        listener.close()
        out.close()

    # tcpin: two clients, each a peer
    tp = free_tcp_port()
    server = open_link(f"tcpin:127.0.0.1:{tp}")
    clients = [socket.create_connection(("127.0.0.1", tp), timeout=1.0) for _ in range(2)]
    try:
        end = time.monotonic() + 2
        while len(server.peers) < 2 and time.monotonic() < end:
            server.poll()
            time.sleep(0.01)
        assert len(server.peers) == 2
        server.send_all(server.pack(hb()))
        for c in clients:
            assert new_codec().parse_buffer(c.recv(1000))[0].get_type() == "HEARTBEAT"
        clients[0].close()
        end = time.monotonic() + 2
        while len(server.peers) > 1 and time.monotonic() < end:
            server.poll()
            time.sleep(0.01)
        assert len(server.peers) == 1
    finally:
        for c in clients:
            c.close()
        server.close()

    # tcp client: connects without blocking, reconnect-safe
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    client = open_link(f"tcp:127.0.0.1:{srv.getsockname()[1]}")
    try:
        conn, _ = srv.accept()
        conn.settimeout(1.0)
        end = time.monotonic() + 2
        while not client.fds() and time.monotonic() < end:
            client.poll()
            time.sleep(0.01)
        client.send_all(client.pack(hb()))
        assert new_codec().parse_buffer(conn.recv(1000))[0].get_type() == "HEARTBEAT"
        conn.close()
    finally:
        srv.close()
        client.close()


@pytest.mark.parametrize("bad", ["udpin:nohost", "udpin:127.0.0.1:99999", "tcpin:127.0.0.1:x", "/dev/nonexistent-tty"])
def test_bad_link_strings_are_one_line_errors(bad):
    with pytest.raises(ValueError) as err:
        open_link(bad)
    assert "\n" not in str(err.value)


def test_udp_port_in_use_is_an_error():
    p = free_udp_port()
    a = open_link(f"udpin:127.0.0.1:{p}")
    try:
        with pytest.raises(ValueError) as err:
            open_link(f"udpin:127.0.0.1:{p}")
        assert "in use" in str(err.value)
    finally:
        a.close()
