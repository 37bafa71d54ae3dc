"""MAVLink 2 signing on the launcher's own links (monitor, onboard view), as MAVProxy's `signing setup` does it."""

from __future__ import annotations

import hashlib
from typing import Any

from protocol.mavlink import mavlink

UNSIGNED_OK = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO})
"""Accepted unsigned, as ArduPilot and MAVProxy accept them: the radios' own reports."""


def signing_key(passphrase: str) -> bytes:
    """SHA-256 of the passphrase: the key MAVProxy's `signing setup PASSPHRASE` derives."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def sign_connection(conn: Any, passphrase: str | None, link_id: int = 0) -> None:
    """Sign what `conn` (a pymavlink mavfile) sends, accept only signed messages; no-op without a passphrase."""
    if passphrase is None:
        return
    conn.setup_signing(signing_key(passphrase), sign_outgoing=True, link_id=link_id,
                       allow_unsigned_callback=lambda mav, msg_id: msg_id in UNSIGNED_OK)
