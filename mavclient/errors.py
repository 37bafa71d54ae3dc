"""The error of the pilot's MAVLink client (mavclient/vehicle_link.py re-exports it)."""

from __future__ import annotations

from protocol.errors import XdroneError


class LinkError(XdroneError):
    """The vehicle did not answer or refused something the pilot cannot do without."""
