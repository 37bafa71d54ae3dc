"""The errors of the pilot's MAVLink client (mavclient/vehicle_link.py re-exports them)."""

from __future__ import annotations

from protocol.errors import XdroneError


class LinkError(XdroneError):
    """The vehicle did not answer or refused something the pilot cannot do without."""


class ModeTakenOver(LinkError):
    """The vehicle left GUIDED on its own (a failsafe) or by another's command: the pilot's search cannot go on.

    `mode` is the custom mode the vehicle switched to; `texts` the vehicle's STATUSTEXTs that came with the
    change (its reasons: "Mode RTL (battery failsafe)", "Battery 1 is low ...").
    """

    def __init__(self, mode: int, mode_name: str, texts: list[str]) -> None:
        super().__init__(f"the vehicle left GUIDED for {mode_name}" + (f": {texts[-1]}" if texts else ""))
        self.mode = mode
        self.mode_name = mode_name
        self.texts = list(texts)
