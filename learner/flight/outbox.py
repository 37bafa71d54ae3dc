"""How the pilot's decisions reach the station: each decision (and its estimates' companion) sent on the link."""

from __future__ import annotations

from protocol.decision import Decision
from protocol.decision_extension import DecisionExtension


class DecisionOutbox:
    """Sends each decision the pilot makes, its companion first (a station pairs it with the decision that follows)."""

    def __init__(self, link) -> None:
        self.link = link

    def send(self, decision: Decision, extension: DecisionExtension | None = None) -> None:
        """Publish one decision before its move is flown."""
        if extension is not None:
            extension.send(self.link.mav)
        decision.send(self.link.mav)

    def settle(self) -> None:
        """Called after the move is flown and before the next decision (nothing to wait for when sent once)."""

    def as_dict(self) -> dict:
        """What the outbox did, for the flight log."""
        return {}
