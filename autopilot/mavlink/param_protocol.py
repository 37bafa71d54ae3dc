"""The MAVLink parameter protocol over the vehicle's ParamTable.

PARAM_REQUEST_LIST streams every parameter to the peer that asked (a burst per service call,
so a list does not stall the simulation nor overflow a UDP buffer); PARAM_REQUEST_READ
answers by name or by index; PARAM_SET validates, sets and echoes PARAM_VALUE to every link
(as ArduPilot does, so all ground stations see the change). A refused set gets a STATUSTEXT
with the reason and an echo of the unchanged value, which is how a ground station learns
that the set did not take. Integer parameters are sent with their integer type and the value
as a float (C-cast encoding, advertised in AUTOPILOT_VERSION), as ArduPilot does.
"""

from __future__ import annotations

import math
from typing import Callable

from autopilot.mavlink.dialect import mavlink

BURST = 25
"""PARAM_VALUE messages per service call while a list is being sent."""

Send = Callable[..., None]  # send(msg, peer=None): None means every link


def _name(raw) -> str:
    """A param_id field as a clean string (null padding and non-ASCII removed)."""
    if isinstance(raw, (bytes, bytearray)):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0].strip()


class ParamProtocol:
    """Answers PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET from one table."""

    def __init__(self, table, send: Send, statustext: Callable[..., None]) -> None:
        self.table = table
        self.send = send
        self.statustext = statustext
        self._lists: dict = {}  # peer -> next index to send

    def value_msg(self, name: str) -> "mavlink.MAVLink_param_value_message":
        """PARAM_VALUE for one parameter."""
        spec = self.table.spec(name)
        return mavlink.MAVLink_param_value_message(
            name.encode("ascii"), float(self.table.get(name)), spec.mav_type, len(self.table), self.table.index(name))

    def handle(self, peer, msg) -> bool:
        """Handle a parameter message; False when it is not one."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            self._lists[peer] = 0
        elif kind == "PARAM_REQUEST_READ":
            self._read(peer, msg)
        elif kind == "PARAM_SET":
            self._set(peer, msg)
        else:
            return False
        return True

    def _read(self, peer, msg) -> None:
        index = msg.param_index
        try:
            name = self.table.name_at(index) if index >= 0 else _name(msg.param_id)
            self.table.get(name)
        except (IndexError, KeyError):
            what = f"index {index}" if index >= 0 else repr(_name(msg.param_id))
            self.statustext(mavlink.MAV_SEVERITY_WARNING, f"Param: no parameter {what}", peer)
            return
        self.send(self.value_msg(name), peer)

    def _set(self, peer, msg) -> None:
        name = _name(msg.param_id)
        if name not in self.table:
            self.statustext(mavlink.MAV_SEVERITY_WARNING, f"Param: unknown parameter {name!r}", peer)
            return
        value = msg.param_value
        try:
            if not math.isfinite(value):
                raise ValueError(f"{name}: not a finite number")
            self.table.set(name, value)
        except ValueError as exc:
            self.statustext(mavlink.MAV_SEVERITY_WARNING, f"Param: {exc}", peer)
            self.send(self.value_msg(name), peer)  # the unchanged value tells the GCS it failed
            return
        self.send(self.value_msg(name), None)

    def service(self) -> None:
        """Send the next burst of every list in progress."""
        if not self._lists:
            return
        names = self.table.names()
        for peer, start in list(self._lists.items()):
            stop = min(start + BURST, len(names))
            for name in names[start:stop]:
                self.send(self.value_msg(name), peer)
            if stop >= len(names):
                del self._lists[peer]
            else:
                self._lists[peer] = stop

    def forget(self, peer) -> None:
        """Stop a list in progress to a peer that went away."""
        self._lists.pop(peer, None)
