"""pymavlink set up for MAVLink 2, and the ids and helpers every introspection process shares.

pymavlink picks its wire protocol when `mavutil` is first imported (the MAVLINK20 environment
variable); STATUSTEXT chunks (id, chunk_seq) and DEBUG_FLOAT_ARRAY exist only in MAVLink 2,
so this module sets it before the import and re-selects the dialect if someone imported
mavutil for MAVLink 1 earlier.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402  (must follow the environment set-up above)

if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0":  # imported earlier for MAVLink 1
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect("ardupilotmega")

mavlink = mavutil.mavlink
"""The MAVLink 2 ardupilotmega dialect module (message classes and enums)."""

STATION_SYSID = 252
STATION_COMPID = 190  # MAV_COMP_ID_MISSIONPLANNER
PILOT_SYSID = 253
PILOT_COMPID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
VEHICLE_SYSID = 1
VEHICLE_COMPID = 1

CONNECTION_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:", "file:")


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
    """Open a pymavlink connection speaking MAVLink 2 as the given system/component."""
    conn = check_connection_string(conn)
    if conn.startswith("file:"):
        conn = conn[len("file:"):]
    if os.path.isfile(conn):
        return open_log(conn, source_system, source_component)
    return mavutil.mavlink_connection(conn, source_system=source_system, source_component=source_component,
                                      dialect="ardupilotmega", **kwargs)


def send_heartbeat(mav) -> None:
    """A ground-station heartbeat: MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, state active."""
    mav = getattr(mav, "mav", mav)
    mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)


def open_log(path: str | os.PathLike, source_system: int = STATION_SYSID, source_component: int = STATION_COMPID):
    """pymavlink's tlog reader on a file, read-only, with robust parsing (mavmmaplog, as
    mavlink_connection() picks for a .tlog; plain mavlogfile for an empty file, which mmap refuses).

    Opened directly rather than through mavlink_connection(), which guesses from the name: a
    ".bin" would be read as a DataFlash log, and a path containing "/bin/" would be executed.
    """
    path = os.fspath(path)
    if os.path.getsize(path) == 0:
        return mavutil.mavlogfile(path, robust_parsing=True, source_system=source_system,
                                  source_component=source_component)
    conn = mavutil.mavmmaplog(path)
    conn.mav.srcSystem, conn.mav.srcComponent = source_system, source_component
    return conn
