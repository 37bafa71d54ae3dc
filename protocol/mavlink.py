"""MAVLink 2 with ArduPilot's dialect, the system/component ids, connections and logs: set up once.

pymavlink picks its wire protocol when `mavutil` is first imported (the MAVLINK20 environment
variable); STATUSTEXT chunks (id, chunk_seq) and DEBUG_FLOAT_ARRAY exist only in MAVLink 2,
so this module sets it before the import. It then selects the ardupilotmega dialect (which
`mavlink_connection(dialect=...)` would select anyway, for the whole process), also when
someone imported mavutil for MAVLink 1 earlier, so `mavlink` below is the one dialect module of
every process: the vehicle's codec, the pilot's and the station's connections, the log reader.
"""

from __future__ import annotations

import os

import signal  # noqa: E402

os.environ.setdefault("MAVLINK20", "1")

# Why the mask: pymavlink's mavextra imports numpy under a bare `except:`, which swallows a Ctrl-C that
# lands during that import (a launcher stopping its children as they start); that child then ran on until
# SIGTERM. Blocked, the SIGINT waits and is delivered as the import ends, where it interrupts as usual.
_masked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
try:
    from pymavlink import mavutil  # noqa: E402  (must follow the environment set-up above)
finally:
    signal.pthread_sigmask(signal.SIG_SETMASK, _masked)

if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0" or mavutil.current_dialect != "ardupilotmega":
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect("ardupilotmega")

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402  (the module set_dialect selected)

# pymavlink's connections keep the last message of every *instance* of an instanced message type
# (33 of them; DEBUG_FLOAT_ARRAY's instance is array_id, our decision's step): the station kept one
# message per decision (the soak: +3.6 KiB a decision) and any sender could grow it at will (the
# fuzz: +14 MiB in 20 000 packets). Nothing of ours reads the instances: keep the latest of a type.
for _cls in mavlink.mavlink_map.values():
    _cls.instance_field = None

__all__ = ["mavlink", "mavutil", "new_codec", "connect", "check_connection_string", "open_log",
           "gcs_heartbeat", "send_heartbeat", "parse_datagram", "recv_datagram"]

# Who is who on the network (docs/interfaces.md).
VEHICLE_SYSID = 1
VEHICLE_COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1  # 1
PILOT_SYSID = 253
PILOT_COMPID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
STATION_SYSID = 252
STATION_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190
MONITOR_SYSID = 251
"""The scenario launcher's listener, which checks what the station said (component STATION_COMPID)."""

CONNECTION_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:", "file:")


def new_codec(system: int = VEHICLE_SYSID, component: int = VEHICLE_COMPID) -> mavlink.MAVLink:
    """A MAVLink 2 encoder/parser that never raises on bad bytes (robust parsing)."""
    codec = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    codec.robust_parsing = True
    return codec


MAGIC = (mavlink.PROTOCOL_MARKER_V1, mavlink.PROTOCOL_MARKER_V2)
DATAGRAM_READS = 256
"""Datagrams `recv_datagram` reads per call at most, so a flood cannot starve the caller."""


def parse_datagram(codec: mavlink.MAVLink, data: bytes) -> list:
    """Every message in one UDP datagram; a partial frame left by an earlier datagram is dropped as BAD_DATA
    when this one begins with a magic byte.

    pymavlink parses UDP as a byte stream, so a truncated or lying frame (a length byte that claims
    more than it carries) swallowed the start of the next datagram: the fuzz campaign lost one valid
    decision in three behind garbage. Senders put whole frames in a datagram; a bridge that splits
    frames across datagrams loses a frame only when a continuation happens to begin with a magic byte.
    """
    out = []
    pending = codec.buf_len()
    if pending and data and data[0] in MAGIC:
        out.append(mavlink.MAVLink_bad_data(bytes(codec.buf[codec.buf_index:]), "truncated frame"))
        codec.buf, codec.buf_index = bytearray(), 0
        codec.expected_length = mavlink.HEADER_LEN_V1 + 2
        codec.total_receive_errors += 1
    out += codec.parse_buffer(data) or []
    return out


def recv_datagram(conn) -> list | None:
    """The messages of the UDP datagrams waiting on a mavutil UDP connection (mavudp), posted as recv_msg
    posts them; None when none was waiting. See `parse_datagram`."""
    got = None
    for _ in range(DATAGRAM_READS):
        data = conn.recv()
        if not data:
            break
        if conn.first_byte:
            conn.auto_mavlink_version(data)
        got = got or []
        for msg in parse_datagram(conn.mav, data):
            if msg.get_msgId() >= 0:  # not BAD_DATA or an unknown id: each of those would be kept by type
                conn.post_message(msg)
            got.append(msg)
    return got


LISTENING: tuple[str, ...] = ("udpin", "udp", "tcpin")


def listens_beyond_machine(name: str) -> bool:
    """True for a link that accepts peers from other machines (a listening link on a non-loopback address)."""
    scheme, sep, rest = name.partition(":")
    if scheme in LISTENING and sep:
        host = rest.rpartition(":")[0]
    elif sep and rest.isdigit():  # bare HOST:PORT is a udp input, as in mavutil
        host = scheme
    else:
        return False  # outgoing links and serial devices reach only the peer they name
    host = host.strip("[]").lower()
    return not (host == "localhost" or host.startswith("127.") or host == "::1")


def check_connection_string(conn: str) -> str:
    """Accept pymavlink connection strings (udpin:/udpout:/tcp:/... or a file/device path); ValueError otherwise."""
    conn = conn.strip()
    if not conn:
        raise ValueError("empty connection string")
    if ":" in conn and not conn.startswith(CONNECTION_PREFIXES) and not os.path.exists(conn):
        head = conn.split(":", 1)[0]
        if not head.startswith(("/", ".")) and len(head) > 1:  # "C:" style or odd paths fall through
            raise ValueError(f"unknown connection string {conn!r}; use udpin:HOST:PORT, udpout:HOST:PORT, "
                             "tcp:HOST:PORT or a file path")
    return conn


def connect(conn: str, source_system: int = STATION_SYSID, source_component: int = STATION_COMPID, **kwargs):
    """Open a pymavlink connection speaking MAVLink 2 as the given system/component (a log file: read-only)."""
    conn = check_connection_string(conn)
    if conn.startswith("file:"):
        conn = conn[len("file:"):]
    if os.path.isfile(conn):
        return open_log(conn, source_system, source_component)
    return mavutil.mavlink_connection(conn, source_system=source_system, source_component=source_component,
                                      dialect="ardupilotmega", **kwargs)


def gcs_heartbeat() -> mavlink.MAVLink_heartbeat_message:
    """The heartbeat of a ground-station-like component: MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, state active."""
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                             mavlink.MAV_STATE_ACTIVE, 3)


def send_heartbeat(mav) -> None:
    """Send `gcs_heartbeat()` on a pymavlink connection (mavfile) or MAVLink object."""
    getattr(mav, "mav", mav).send(gcs_heartbeat())


class TlogReader(mavutil.mavmmaplog):
    """pymavlink's tlog reader, which asks for no more bytes than the shortest frame before a frame starts.

    pymavlink reads a frame's first `expected_length` bytes, and leaves that at 12 (a MAVLink 2
    header and CRC) after a MAVLink 2 frame: a MAVLink 1 frame shorter than 12 bytes (e.g.
    MISSION_CLEAR_ALL) then took the first bytes of the next record's timestamp, and the next
    message was lost as BAD_DATA. 8 bytes (the shortest MAVLink 1 frame) never reach past a frame.
    """

    def recv_msg(self):
        if self.mav.buf_len() == 0:
            self.mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        return super().recv_msg()


def open_log(path: str | os.PathLike, source_system: int = STATION_SYSID, source_component: int = STATION_COMPID):
    """pymavlink's tlog reader on a file, read-only, with robust parsing (mavmmaplog as `TlogReader`, as
    mavlink_connection() picks for a .tlog; plain mavlogfile for an empty file, which mmap refuses).

    Opened directly rather than through mavlink_connection(), which guesses from the name: a
    ".bin" would be read as a DataFlash log, and a path containing "/bin/" would be executed.
    """
    path = os.fspath(path)
    if os.path.getsize(path) == 0:
        return mavutil.mavlogfile(path, robust_parsing=True, source_system=source_system,
                                  source_component=source_component)
    conn = TlogReader(path)
    conn.mav.srcSystem, conn.mav.srcComponent = source_system, source_component
    return conn
