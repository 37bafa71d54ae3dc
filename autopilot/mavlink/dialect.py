"""The vehicle's view of the one MAVLink set-up (`protocol.mavlink`): ArduPilot's dialect, version 2 framing.

Kept so the endpoint's modules keep one short import; the set-up itself lives in the protocol package.
"""

from __future__ import annotations

from protocol.mavlink import mavlink, new_codec

__all__ = ["mavlink", "new_codec"]
