"""MAVLink links from pymavlink connection strings, each serving one or more peers.

A *link* is one connection string (``udpin:0.0.0.0:14550``, ``udpout:127.0.0.1:14550``,
``tcpin:0.0.0.0:5760``, ``tcp:host:port``, or anything else ``mavutil.mavlink_connection``
opens, such as a serial port). A *peer* is one remote end on it: every address that has sent
a datagram to a ``udpin`` link, every client accepted by a ``tcpin`` link, the one destination
of a ``udpout``/``tcp`` link. Each peer has its own parser, so garbage from one client cannot
corrupt another client's byte stream, and the router can answer the peer that asked.

Why our own UDP/TCP sockets instead of ``mavutil``'s: ``mavutil.mavudp`` in server mode
mixes all senders into one parser and cannot send to all but one of them (routing must not
echo a message back to its sender), and ``mavutil.mavtcp`` blocks while it retries a connect.
The connection-string syntax is pymavlink's; other schemes fall back to ``mavutil`` itself.

Every link packs the vehicle's own messages with its own encoder, so each link sees a
gap-free sequence number as it would from one ArduPilot channel.
"""

from __future__ import annotations

import errno
import socket
import time
from typing import Iterable

from autopilot.mavlink.dialect import new_codec
from protocol.mavlink import parse_datagram

MAX_UDP_PEERS = 16
"""A ``udpin`` link remembers this many senders; the one heard from longest ago is dropped."""
READ_BUDGET = 256
"""Datagrams/reads per link per poll, so a flood cannot starve the simulation."""
TCP_RETRY_S = 1.0
"""Wall-clock seconds between connect attempts of a ``tcp:`` client link."""


class Peer:
    """One remote end of a link: its parser, its address, and what it has been seen to be."""

    __slots__ = ("link", "address", "parser", "last_heard", "systems", "_send")

    def __init__(self, link: "Link", address, send) -> None:
        self.link = link
        self.address = address
        self.parser = link.new_parser()
        self.last_heard = time.monotonic()
        self.systems: set[int] = set()
        self._send = send

    def send(self, buf: bytes) -> None:
        """Send raw bytes to this peer; a dead peer is not an error for the vehicle."""
        try:
            self._send(buf)
        except OSError:
            pass

    def parse(self, data: bytes) -> list:
        """Parse received bytes into messages (bad CRCs and garbage come back as bad_data).

        On UDP each read is one datagram, which starts a new frame when it begins with a magic byte
        (`protocol.mavlink.parse_datagram`): a truncated datagram cannot swallow the next one.
        """
        try:
            if self.link.datagrams:
                return parse_datagram(self.parser, data)
            return self.parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises on a few malformed headers even when robust
            self.parser = self.link.new_parser()
            return []

    def __repr__(self) -> str:
        return f"Peer({self.link.name}, {self.address})"


class Link:
    """Base class: a named connection with peers and its own sequence-numbered encoder."""

    datagrams = False
    """True when each poll() result is one whole datagram (UDP), False for a byte stream."""

    def __init__(self, name: str, system: int = 1, component: int = 1) -> None:
        self.name = name
        self.encoder = new_codec(system, component)
        self.peers: list[Peer] = []
        self._parser_factory = new_codec

    def new_parser(self):
        """A parser for one new peer (the vehicle's signing checks, once `use_parsers` has set them)."""
        return self._parser_factory()

    def use_parsers(self, factory) -> None:
        """Make every peer's parser with `factory` from now on, and replace those of the current peers."""
        self._parser_factory = factory
        for peer in self.peers:
            peer.parser = factory()

    def pack(self, msg) -> bytes:
        """Pack one of the vehicle's messages with this link's next sequence number."""
        buf = msg.pack(self.encoder)
        self.encoder.seq = (self.encoder.seq + 1) & 0xFF
        return buf

    def fds(self) -> list:
        """Sockets (or file descriptors) to wait on with select()."""
        raise NotImplementedError

    def poll(self) -> list[tuple[Peer, bytes]]:
        """Read whatever has arrived without blocking: (peer, bytes) pairs."""
        raise NotImplementedError

    def send_all(self, buf: bytes, exclude: Peer | None = None) -> None:
        """Send raw bytes to every peer of this link except `exclude`."""
        for peer in self.peers:
            if peer is not exclude:
                peer.send(buf)

    def close(self) -> None:
        """Release the sockets."""

    def describe(self) -> str:
        """What the ready message shows for this link."""
        return self.name


class UdpInLink(Link):
    """``udpin:host:port``: listens; every sender becomes a peer and gets all telemetry."""

    datagrams = True

    def __init__(self, name: str, host: str, port: int, **kw) -> None:
        super().__init__(name, **kw)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # no SO_REUSEADDR (unlike mavutil): on Linux it lets two vehicles share a UDP port and
        # split its traffic silently; a second vehicle on the port must fail with "in use"
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self._by_addr: dict = {}

    def fds(self) -> list:
        return [self.sock]

    def _peer(self, addr) -> Peer:
        peer = self._by_addr.get(addr)
        if peer is None:
            if len(self.peers) >= MAX_UDP_PEERS:
                oldest = min(self.peers, key=lambda p: p.last_heard)
                self.peers.remove(oldest)
                del self._by_addr[oldest.address]
            sock = self.sock
            peer = Peer(self, addr, lambda buf, a=addr: sock.sendto(buf, a))
            self._by_addr[addr] = peer
            self.peers.append(peer)
        return peer

    def poll(self) -> list[tuple[Peer, bytes]]:
        out = []
        now = time.monotonic()
        for _ in range(READ_BUDGET):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ECONNREFUSED reported for an earlier send
                continue
            peer = self._peer(addr)
            peer.last_heard = now
            out.append((peer, data))
        return out

    def close(self) -> None:
        self.sock.close()

    def describe(self) -> str:
        host, port = self.sock.getsockname()[:2]
        return f"udpin:{host}:{port}"


class UdpOutLink(Link):
    """``udpout:host:port``: sends to one address and reads what comes back."""

    datagrams = True

    def __init__(self, name: str, host: str, port: int, **kw) -> None:
        super().__init__(name, **kw)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        dest = (socket.gethostbyname(host), port)
        sock = self.sock
        self.peers.append(Peer(self, dest, lambda buf: sock.sendto(buf, dest)))

    def fds(self) -> list:
        return [self.sock]

    def poll(self) -> list[tuple[Peer, bytes]]:
        out = []
        peer = self.peers[0]
        for _ in range(READ_BUDGET):
            try:
                data, _addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # nobody listening yet at the destination
                continue
            peer.last_heard = time.monotonic()
            out.append((peer, data))
        return out

    def close(self) -> None:
        self.sock.close()


class TcpInLink(Link):
    """``tcpin:host:port``: a TCP server; every accepted client is a peer."""

    def __init__(self, name: str, host: str, port: int, **kw) -> None:
        super().__init__(name, **kw)
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind((host, port))
        self.listener.listen(8)
        self.listener.setblocking(False)
        self._socks: dict[Peer, socket.socket] = {}

    def fds(self) -> list:
        return [self.listener, *self._socks.values()]

    def _accept(self) -> None:
        while True:
            try:
                conn, addr = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            peer = Peer(self, addr, conn.send)
            self._socks[peer] = conn
            self.peers.append(peer)

    def _drop(self, peer: Peer) -> None:
        conn = self._socks.pop(peer, None)
        if conn is not None:
            conn.close()
        if peer in self.peers:
            self.peers.remove(peer)

    def poll(self) -> list[tuple[Peer, bytes]]:
        self._accept()
        out = []
        for peer, conn in list(self._socks.items()):
            try:
                data = conn.recv(65536)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                self._drop(peer)
                continue
            if not data:  # the client closed the connection
                self._drop(peer)
                continue
            peer.last_heard = time.monotonic()
            out.append((peer, data))
        return out

    def send_all(self, buf: bytes, exclude: Peer | None = None) -> None:
        for peer in list(self.peers):
            if peer is exclude:
                continue
            try:
                self._socks[peer].send(buf)
            except BlockingIOError:
                pass  # a slow client loses telemetry rather than stalling the vehicle
            except OSError:
                self._drop(peer)

    def close(self) -> None:
        for peer in list(self.peers):
            self._drop(peer)
        self.listener.close()


class TcpClientLink(Link):
    """``tcp:host:port``: connects to a TCP server, and reconnects without blocking the vehicle."""

    def __init__(self, name: str, host: str, port: int, **kw) -> None:
        super().__init__(name, **kw)
        self.dest = (host, port)
        self.sock: socket.socket | None = None
        self._connected = False
        self._next_try = 0.0
        self._try_connect()

    def _try_connect(self) -> None:
        now = time.monotonic()
        if now < self._next_try:
            return
        self._next_try = now + TCP_RETRY_S
        self._close_sock()
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)
        err = sock.connect_ex(self.dest)
        if err not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK):
            sock.close()
            return
        self.sock = sock
        self.peers = [Peer(self, self.dest, self._send)]

    def _send(self, buf: bytes) -> None:
        if self.sock is not None and self._connected:
            try:
                self.sock.send(buf)
            except BlockingIOError:
                pass
            except OSError:
                self._close_sock()

    def _close_sock(self) -> None:
        if self.sock is not None:
            self.sock.close()
        self.sock = None
        self._connected = False

    def fds(self) -> list:
        return [self.sock] if self.sock is not None and self._connected else []

    def poll(self) -> list[tuple[Peer, bytes]]:
        if self.sock is None:
            self._try_connect()
            return []
        if not self._connected:
            err = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
            if err == 0:
                try:
                    self.sock.getpeername()
                    self._connected = True
                    self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                except OSError:
                    return []  # still connecting
            else:
                self._close_sock()
                return []
        try:
            data = self.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            self._close_sock()
            return []
        if not data:
            self._close_sock()
            return []
        return [(self.peers[0], data)]

    def close(self) -> None:
        self._close_sock()


class MavutilLink(Link):
    """Any other connection string (serial ports, ...): one peer through ``mavutil``."""

    def __init__(self, name: str, **kw) -> None:
        super().__init__(name, **kw)
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(name, source_system=self.encoder.srcSystem,
                                               source_component=self.encoder.srcComponent)
        self.peers.append(Peer(self, name, self.conn.write))

    def fds(self) -> list:
        fd = getattr(self.conn, "fd", None)
        return [fd] if isinstance(fd, int) and fd >= 0 else []

    def poll(self) -> list[tuple[Peer, bytes]]:
        try:
            data = self.conn.recv(4096)
        except Exception:
            return []
        return [(self.peers[0], bytes(data))] if data else []

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:
            pass


def _host_port(rest: str, name: str) -> tuple[str, int]:
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"bad link {name!r}: expected SCHEME:HOST:PORT, e.g. udpin:0.0.0.0:14550")
    return host, int(port)


def open_link(name: str, system: int = 1, component: int = 1) -> Link:
    """Open one link from a pymavlink connection string; ValueError with one line when bad."""
    kw = {"system": system, "component": component}
    scheme, sep, rest = name.partition(":")
    try:
        if scheme in ("udpin", "udp") and sep:
            return UdpInLink(name, *_host_port(rest, name), **kw)
        if scheme == "udpout" and sep:
            return UdpOutLink(name, *_host_port(rest, name), **kw)
        if scheme == "tcpin" and sep:
            return TcpInLink(name, *_host_port(rest, name), **kw)
        if scheme == "tcp" and sep:
            return TcpClientLink(name, *_host_port(rest, name), **kw)
        if sep and rest.isdigit():  # bare host:port means udp input, as in mavutil
            return UdpInLink(name, scheme, int(rest), **kw)
        return MavutilLink(name, **kw)
    except ValueError:
        raise
    except OSError as exc:
        raise ValueError(f"cannot open link {name!r}: {exc.strerror or exc}") from None
    except Exception as exc:  # mavutil raises many types for a bad device
        raise ValueError(f"cannot open link {name!r}: {exc}") from None


def all_fds(links: Iterable[Link]) -> list:
    """Every socket of every link, for select()."""
    return [fd for link in links for fd in link.fds()]
