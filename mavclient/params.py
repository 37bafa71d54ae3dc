"""Parameters and texts the pilot exchanges with the vehicle beside flying: PARAM_REQUEST_READ and STATUSTEXT."""

from __future__ import annotations

import math

from mavclient.errors import LinkError
from protocol.mavlink import mavlink
from protocol.statustext import TextIds, statustext_messages

PARAM_WAIT_S = 1.0
"""Wall-clock seconds for one PARAM_VALUE answer (a protocol answer: the vehicle answers while held)."""
PARAM_ATTEMPTS = 3


def read_params(link, names: tuple[str, ...]) -> dict[str, float]:
    """The named parameters' values; a parameter the vehicle does not answer for is left out (NaN never stored)."""
    values: dict[str, float] = {}

    def on_value(msg) -> None:
        if msg.get_type() != "PARAM_VALUE":
            return
        pid = msg.param_id
        if isinstance(pid, bytes):
            pid = pid.split(b"\0", 1)[0].decode("ascii", "replace")
        if pid in names and math.isfinite(msg.param_value):
            values[pid] = float(msg.param_value)

    link.listeners.append(on_value)
    try:
        for name in names:
            for _ in range(PARAM_ATTEMPTS):
                if name in values:
                    break
                link.mav.mav.param_request_read_send(link.target_system, link.target_component, name.encode(), -1)
                try:
                    link.wait(lambda: name in values, wall_timeout=PARAM_WAIT_S, what=f"parameter {name}")
                except LinkError:
                    continue
    finally:
        link.listeners.remove(on_value)
    return values


_TEXT_IDS = TextIds()


def send_text(link, text: str, severity: int = mavlink.MAV_SEVERITY_NOTICE) -> None:
    """Send `text` as STATUSTEXT (chunked past 50 characters, as protocol/statustext.py does for everyone)."""
    for msg in statustext_messages(text, _TEXT_IDS, severity):
        link.mav.mav.send(msg)
