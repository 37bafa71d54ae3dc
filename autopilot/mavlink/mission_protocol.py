"""The MAVLink mission protocol: upload, download, clear, set-current, with wall-clock retries.

Upload: MISSION_COUNT -> MISSION_REQUEST(0) -> MISSION_ITEM_INT or MISSION_ITEM(0) -> ... -> MISSION_ACK.
The vehicle asks with MISSION_REQUEST, as ArduPilot's MissionItemProtocol does: DroneKit and the
classic pymavlink/mavwp upload loops answer only that, and MAVProxy, MAVSDK (for an ArduPilot)
and QGroundControl answer it with MISSION_ITEM_INT. A download answers MISSION_REQUEST_INT with
MISSION_ITEM_INT and MISSION_REQUEST with MISSION_ITEM.

Item 0 is home, as in ArduPilot: a download always has it (MISSION_COUNT is at least 1, even
with no mission stored), it is accepted (and ignored) on upload, and AUTO flies from item 1;
MISSION_CURRENT and MISSION_ITEM_REACHED count in the same numbering.

A request that gets no item is sent again after ``RESEND_S`` of WALL-CLOCK time (a peer that
is alive answers in milliseconds whatever the simulation speed; see design.md "Two clocks");
after ``MAX_RESENDS`` the upload is cancelled with a MISSION_ACK and a STATUSTEXT.

The protocol works on ``autopilot.mission_items.MissionItem`` lists; a ``MissionStore`` (the endpoint's adapter to the
Vehicle) keeps and executes them. Only the MISSION type is stored: FENCE and RALLY lists are
reported empty and uploads of them refused as unsupported.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Protocol

from autopilot.mavlink.dialect import mavlink
from autopilot.mission_items import MissionItem

M = mavlink
RESEND_S = 1.0
"""Wall-clock seconds before a MISSION_REQUEST is sent again."""
MAX_RESENDS = 5
"""Resends of one request before the upload is given up."""
MAX_ITEMS = 700
"""Largest mission accepted (ArduCopter's storage holds about this many)."""

GLOBAL_FRAMES = frozenset({
    M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})


def item_from_msg(msg) -> MissionItem:
    """A MissionItem from MISSION_ITEM_INT (scaled ints) or MISSION_ITEM (floats)."""
    x, y = float(msg.x), float(msg.y)
    if msg.get_type() == "MISSION_ITEM_INT":
        scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1e4
        if msg.frame != M.MAV_FRAME_MISSION:
            x, y = x / scale, y / scale
    return MissionItem(seq=msg.seq, command=msg.command, frame=msg.frame, param1=float(msg.param1),
                       param2=float(msg.param2), param3=float(msg.param3), param4=float(msg.param4),
                       x=x, y=y, z=float(msg.z), current=msg.current, autocontinue=msg.autocontinue)


def item_problem(item: MissionItem) -> str | None:
    """Why the item cannot be flown, judged on its encoding alone (None when fine)."""
    values = (item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z)
    # NaN is legal in params 1-4 (MAVLink: "use current"), never in the position
    if not all(math.isfinite(v) for v in (item.x, item.y, item.z)):
        return "position is not a finite number"
    if any(math.isinf(v) for v in values):
        return "a parameter is infinite"
    if item.frame in GLOBAL_FRAMES and item.command != M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        if not (-90.0 <= item.x <= 90.0 and -180.0 <= item.y <= 180.0):
            return f"latitude/longitude {item.x:g}, {item.y:g} out of range"
    return None


def item_to_int_msg(item: MissionItem, target_system: int, target_component: int) -> "mavlink.MAVLink_mission_item_int_message":
    """As MISSION_ITEM_INT for a download."""
    x, y = item.x, item.y
    if item.frame != M.MAV_FRAME_MISSION:
        scale = 1e7 if item.frame in GLOBAL_FRAMES else 1e4
        x, y = x * scale, y * scale
    return M.MAVLink_mission_item_int_message(
        target_system, target_component, item.seq, item.frame, item.command, item.current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, _i32(x), _i32(y), item.z, M.MAV_MISSION_TYPE_MISSION)


def item_to_float_msg(item: MissionItem, target_system: int, target_component: int) -> "mavlink.MAVLink_mission_item_message":
    """As the deprecated MISSION_ITEM for a download."""
    return M.MAVLink_mission_item_message(
        target_system, target_component, item.seq, item.frame, item.command, item.current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z, M.MAV_MISSION_TYPE_MISSION)


def _i32(v: float) -> int:
    return max(-2**31, min(2**31 - 1, int(round(v))))


class MissionStore(Protocol):
    """Where the mission lives (the endpoint adapts the Vehicle to this)."""

    def items(self) -> list[MissionItem]:
        """The stored mission, item 0 = home."""

    def replace(self, items: list[MissionItem]) -> tuple[int, str | None]:
        """Store a new mission; (MAV_MISSION_RESULT, reason when refused)."""

    def clear(self) -> None:
        """Remove the mission."""

    def set_current(self, seq: int) -> str | None:
        """Make `seq` the current item; the reason when refused."""

    # optional: guided(item) -> MAV_MISSION_RESULT for MISSION_ITEM with current=2


@dataclass
class _Upload:
    peer: object
    sysid: int
    compid: int
    count: int
    items: list
    last_request: float
    resends: int = 0


class MissionProtocol:
    """The mission protocol state machine of the vehicle (one upload at a time)."""

    def __init__(self, store: MissionStore, send: Callable[..., None], statustext: Callable[..., None],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.store = store
        self.send = send
        self.statustext = statustext
        self.clock = clock
        self.upload: _Upload | None = None

    # ---- dispatch
    def handle(self, peer, msg) -> bool:
        """Handle a mission message; False when it is not one."""
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return False
        handler(self, peer, msg)
        return True

    def _ack(self, peer, msg, result: int, mission_type: int = M.MAV_MISSION_TYPE_MISSION) -> None:
        self.send(M.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), result, mission_type), peer)

    # ---- upload
    def _count(self, peer, msg) -> None:
        mtype = getattr(msg, "mission_type", 0)
        if mtype != M.MAV_MISSION_TYPE_MISSION:
            self._ack(peer, msg, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if self.upload is not None and self.upload.peer is not peer:
            self.statustext(M.MAV_SEVERITY_WARNING, "Mission: another upload is in progress", peer)
            self._ack(peer, msg, M.MAV_MISSION_DENIED)
            return
        if msg.count == 0:
            self.upload = None
            self.store.clear()
            self._ack(peer, msg, M.MAV_MISSION_ACCEPTED)
            return
        if msg.count > MAX_ITEMS:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Mission: {msg.count} items is more than {MAX_ITEMS}", peer)
            self._ack(peer, msg, M.MAV_MISSION_NO_SPACE)
            return
        self.upload = _Upload(peer, msg.get_srcSystem(), msg.get_srcComponent(), msg.count, [], 0.0)
        self._request(self.upload)

    def _request(self, up: _Upload) -> None:
        seq = len(up.items)
        up.last_request = self.clock()
        self.send(M.MAVLink_mission_request_message(up.sysid, up.compid, seq, M.MAV_MISSION_TYPE_MISSION), up.peer)

    def _item(self, peer, msg) -> None:
        if msg.current == 2:  # not an upload: ArduPilot's "guided mode waypoint" (MAVProxy `guided`)
            guided = getattr(self.store, "guided", None)
            item = item_from_msg(msg)
            problem = item_problem(item)
            result = M.MAV_MISSION_ERROR if guided is None or problem else guided(item)
            self._ack(peer, msg, result)
            return
        up = self.upload
        if up is None or peer is not up.peer or getattr(msg, "mission_type", 0) != M.MAV_MISSION_TYPE_MISSION:
            return  # not part of an upload from this peer: nothing was asked for
        expected = len(up.items)
        if msg.seq < expected:
            return  # a duplicate answer to a resent request
        if msg.seq > expected:
            self._request(up)  # one got lost: ask again for the one we need
            return
        item = item_from_msg(msg)
        problem = item_problem(item) if item.seq > 0 else None  # item 0 is home and is not used
        if problem:
            self.upload = None
            self.statustext(M.MAV_SEVERITY_WARNING, f"Mission: item {item.seq} refused: {problem}", peer)
            self._ack(peer, msg, M.MAV_MISSION_INVALID)
            return
        up.items.append(item)
        up.resends = 0
        if len(up.items) < up.count:
            self._request(up)
            return
        self.upload = None
        result, reason = self.store.replace(up.items)
        if reason:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Mission: {reason}", peer)
        self._ack(peer, msg, result)

    # ---- download
    def _request_list(self, peer, msg) -> None:
        mtype = getattr(msg, "mission_type", 0)
        count = len(self.store.items()) if mtype == M.MAV_MISSION_TYPE_MISSION else 0
        self.send(M.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), count, mtype), peer)

    def _request_item(self, peer, msg) -> None:
        mtype = getattr(msg, "mission_type", 0)
        items = self.store.items() if mtype == M.MAV_MISSION_TYPE_MISSION else []
        if not 0 <= msg.seq < len(items):
            self._ack(peer, msg, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        item = items[msg.seq]
        if msg.get_type() == "MISSION_REQUEST_INT":
            self.send(item_to_int_msg(item, msg.get_srcSystem(), msg.get_srcComponent()), peer)
        else:
            self.send(item_to_float_msg(item, msg.get_srcSystem(), msg.get_srcComponent()), peer)

    # ---- the rest
    def _clear(self, peer, msg) -> None:
        mtype = getattr(msg, "mission_type", 0)
        if mtype in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_ALL):
            self.upload = None
            self.store.clear()
        self._ack(peer, msg, M.MAV_MISSION_ACCEPTED, mtype)

    def _set_current(self, peer, msg) -> None:
        reason = self.store.set_current(msg.seq)
        if reason:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Mission: {reason}", peer)

    def _partial(self, peer, msg) -> None:
        self.statustext(M.MAV_SEVERITY_WARNING, "Mission: partial lists are not supported, send the whole mission",
                        peer)
        self._ack(peer, msg, M.MAV_MISSION_UNSUPPORTED, getattr(msg, "mission_type", 0))

    def _peer_ack(self, peer, msg) -> None:
        if self.upload is not None and self.upload.peer is peer:
            # the GCS gave up (or answered with an error) during its own upload
            self.upload = None

    _handlers = {
        "MISSION_COUNT": _count,
        "MISSION_ITEM_INT": _item,
        "MISSION_ITEM": _item,
        "MISSION_REQUEST_LIST": _request_list,
        "MISSION_REQUEST_INT": _request_item,
        "MISSION_REQUEST": _request_item,
        "MISSION_CLEAR_ALL": _clear,
        "MISSION_SET_CURRENT": _set_current,
        "MISSION_ACK": _peer_ack,
        "MISSION_WRITE_PARTIAL_LIST": _partial,
        "MISSION_REQUEST_PARTIAL_LIST": _partial,
    }

    def service(self) -> None:
        """Resend an unanswered request, or give up on a silent peer (wall-clock)."""
        up = self.upload
        if up is None or self.clock() - up.last_request < RESEND_S:
            return
        if up.resends >= MAX_RESENDS:
            self.upload = None
            self.statustext(M.MAV_SEVERITY_WARNING, f"Mission: upload timed out waiting for item {len(up.items)}",
                            up.peer)
            self.send(M.MAVLink_mission_ack_message(up.sysid, up.compid, M.MAV_MISSION_OPERATION_CANCELLED,
                                                    M.MAV_MISSION_TYPE_MISSION), up.peer)
            return
        up.resends += 1
        self._request(up)
