"""MAVLink 2 signing on the launcher's own links (monitor, onboard view), with the processes' own key and checks."""

from __future__ import annotations

from typing import Any

from protocol.signing import apply_signing, key_from_passphrase


def sign_connection(conn: Any, passphrase: str | None, link_id: int = 0) -> None:
    """Sign what `conn` sends and accept only signed messages (key SHA-256(passphrase)); no-op without one."""
    if passphrase is not None:
        apply_signing(conn, key_from_passphrase(passphrase), link_id=link_id)
