"""Delivery of decisions: the station acknowledges them and asks for missing ones, as MAVLink's mission protocol does.

Three small messages travel in MAVLink's TUNNEL (id 385), payload type `PAYLOAD_TYPE` (above 32767: a local
payload type, which the TUNNEL definition reserves for uses like this). TUNNEL is addressed
(target_system/target_component), so a vehicle's router takes an acknowledgement to the pilot only, and
MAVProxy, QGroundControl and MAVSDK ignore it (none of them acts on TUNNEL). Little-endian payload:

    ACK      kind 1, flight u32, below u32, n u8, n x step u32   (station -> pilot)
             every step < below is received (0: none known in order), and so are the n steps listed
    REQUEST  kind 2, flight u32, n u8, n x step u32             (station -> pilot, or broadcast)
             send these decisions again; n = 0 (a station starting up): say your STATUS
    STATUS   kind 3, flight u32, latest i32                    (pilot -> station, or broadcast)
             the pilot keeps every decision of this flight, the newest is step `latest` (-1: none yet)

`flight` is a random number the pilot draws for each flight (0 in a REQUEST: any flight), so a station tells
one flight's step 3 from the next flight's and a pilot ignores acknowledgements meant for its predecessor.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

from protocol.mavlink import mavlink

PAYLOAD_TYPE = 0x8D1A
"""TUNNEL payload_type of these messages (a local experiment's code, > 32767)."""
ACK, REQUEST, STATUS = 1, 2, 3
PAYLOAD_BYTES = 128
MAX_ACK_STEPS = (PAYLOAD_BYTES - 10) // 4
"""Steps an ACK lists beyond `below` (28)."""
MAX_REQUEST_STEPS = (PAYLOAD_BYTES - 6) // 4
"""Steps one REQUEST asks for (30)."""


@dataclass(frozen=True)
class Ack:
    """The station has every step < `below` of `flight` and the steps listed."""

    flight: int
    below: int
    steps: tuple[int, ...] = ()

    def covers(self, step: int) -> bool:
        """True when this acknowledgement says `step` arrived."""
        return step < self.below or step in self.steps


@dataclass(frozen=True)
class Request:
    """Send these steps again (none: send your STATUS)."""

    flight: int
    steps: tuple[int, ...] = ()


@dataclass(frozen=True)
class Status:
    """A pilot that keeps its decisions: the flight and its newest step."""

    flight: int
    latest: int


def _steps(steps: tuple[int, ...], limit: int) -> bytes:
    if len(steps) > limit:
        raise ValueError(f"at most {limit} steps in one message, got {len(steps)}")
    return struct.pack(f"<B{len(steps)}I", len(steps), *steps)


def payload(item: Ack | Request | Status) -> bytes:
    """The TUNNEL payload bytes of one message."""
    if isinstance(item, Ack):
        return struct.pack("<BII", ACK, item.flight, item.below) + _steps(item.steps, MAX_ACK_STEPS)
    if isinstance(item, Request):
        return struct.pack("<BI", REQUEST, item.flight) + _steps(item.steps, MAX_REQUEST_STEPS)
    return struct.pack("<BIi", STATUS, item.flight, item.latest)


def message(item: Ack | Request | Status, target: tuple[int, int] = (0, 0)) -> Any:
    """A TUNNEL message carrying `item`, addressed to `target` (sysid, compid; 0, 0 broadcasts)."""
    data = payload(item)
    return mavlink.MAVLink_tunnel_message(target[0], target[1], PAYLOAD_TYPE, len(data),
                                          list(data) + [0] * (PAYLOAD_BYTES - len(data)))


def decode(msg: Any) -> Ack | Request | Status | None:
    """The delivery message a TUNNEL carries; None for any other message; ValueError when it is malformed."""
    if msg.get_type() != "TUNNEL" or msg.payload_type != PAYLOAD_TYPE:
        return None
    raw = bytes(msg.payload)[:msg.payload_length]
    try:
        kind = raw[0]
        if kind == STATUS:
            flight, latest = struct.unpack_from("<Ii", raw, 1)
            return Status(flight, latest)
        head = 9 if kind == ACK else 5
        if kind not in (ACK, REQUEST):
            raise ValueError(f"unknown kind {kind}")
        n = raw[head]
        steps = struct.unpack_from(f"<{n}I", raw, head + 1)
        if kind == ACK:
            flight, below = struct.unpack_from("<II", raw, 1)
            return Ack(flight, below, steps)
        return Request(struct.unpack_from("<I", raw, 1)[0], steps)
    except (IndexError, struct.error) as exc:
        raise ValueError(f"malformed decision delivery message: {exc}") from None


def addressed_to(msg: Any, sysid: int, compid: int) -> bool:
    """True when a TUNNEL is for (sysid, compid): addressed to it, to its system, or broadcast."""
    return msg.target_system in (0, sysid) and msg.target_component in (0, compid)
