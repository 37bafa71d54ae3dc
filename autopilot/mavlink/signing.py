"""The vehicle's MAVLink 2 signing, as ArduPilot's GCS_Signing.cpp does it: one key for every link.

- With a key every link signs what the vehicle sends (link id = the link's index, as ArduPilot
  uses its channel number) with a timestamp that never lags the vehicle's monotonic clock, and
  accepts only messages signed with the key: unsigned, badly signed and replayed messages
  (a timestamp not newer than its stream's last, or a new stream more than a minute behind the
  vehicle's clock) are dropped before routing, counted by kind, and said once per link in a
  STATUSTEXT. RADIO_STATUS and RADIO pass unsigned, as in ArduPilot (a radio cannot sign).
- Every peer's parser shares one incoming state, so the streams' last timestamps are the
  vehicle's, not a peer's: a packet replayed from another address or on another link is a
  replay too (ArduPilot shares `signing_streams` between channels for the same reason).
- SETUP_SIGNING is accepted over a link the operator trusts: with no key yet, any link; with a
  key, only a correctly signed SETUP_SIGNING (an unsigned one is rejected like any unsigned
  message). A key of zeros with timestamp 0 turns signing off (MAVProxy's `signing remove`).
  ArduPilot also trusts its USB port (channel 0) unsigned; the simulated vehicle has none.

The checks themselves are `protocol.signing.CheckedMAVLink` (pymavlink's codec, checks in the
MAVLink C library's order).
"""

from __future__ import annotations

from autopilot.mavlink.links import Link
from protocol.mavlink import VEHICLE_COMPID, VEHICLE_SYSID
from protocol.signing import REJECTED, CheckedMAVLink, MonotonicSigning, allow_unsigned


class VehicleSigning:
    """The key, the shared incoming state, each link's outgoing state and the rejection counts."""

    def __init__(self, key: bytes | None = None) -> None:
        self.incoming = MonotonicSigning()
        self.incoming.allow_unsigned_callback = allow_unsigned
        self.outgoing: dict[Link, MonotonicSigning] = {}
        self.counts: dict[str, int] = dict.fromkeys(REJECTED, 0)
        self.by_link: dict[Link, dict[str, int]] = {}
        self._told: set[Link] = set()
        self.key: bytes | None = None
        self.set_key(key)

    @property
    def enabled(self) -> bool:
        """True while a key is set."""
        return self.key is not None

    def parser(self) -> CheckedMAVLink:
        """A robust MAVLink 2 parser for one peer, checking signatures against the shared state."""
        codec = CheckedMAVLink(None, srcSystem=VEHICLE_SYSID, srcComponent=VEHICLE_COMPID)
        codec.robust_parsing = True
        codec.signing = self.incoming
        return codec

    def attach(self, links: list[Link]) -> None:
        """Give every link its signing encoder and signature-checking peer parsers."""
        for index, link in enumerate(links):
            out = MonotonicSigning()
            out.link_id = index & 0xFF
            self.outgoing[link] = out
            link.encoder.signing = out
            self.by_link[link] = dict.fromkeys(REJECTED, 0)
            link.use_parsers(self.parser)
        self.set_key(self.key)

    def set_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Use `key` on every link from now on (None or 32 zero bytes: signing off)."""
        if key is not None and (len(key) != 32 or not any(key)):
            key = None
        self.key = bytes(key) if key is not None else None
        self.incoming.secret_key = self.key
        self.incoming.timestamp = max(self.incoming.timestamp, int(initial_timestamp))
        for out in self.outgoing.values():
            out.secret_key = self.key
            out.sign_outgoing = self.key is not None
            out.timestamp = max(out.timestamp, int(initial_timestamp))
        self._told.clear()

    def setup(self, msg) -> str:
        """Apply a SETUP_SIGNING the parser let through; what the vehicle says about it."""
        key = bytes(msg.secret_key)
        off = not any(key) and msg.initial_timestamp == 0
        if not off and not any(key):
            return "Signing: refused a key of zeros (send timestamp 0 too to turn signing off)"
        self.set_key(None if off else key, msg.initial_timestamp)
        return "Signing: disabled" if off else "Signing: key set, unsigned messages are now rejected"

    def rejected(self, link: Link, kind: str) -> bool:
        """Count one rejected message; True the first time on `link` (say so once per link)."""
        self.counts[kind] += 1
        per = self.by_link.setdefault(link, dict.fromkeys(REJECTED, 0))
        per[kind] += 1
        if link in self._told:
            return False
        self._told.add(link)
        return True

    def summary(self) -> str:
        """'N unsigned, N bad signature, N replayed' for the closing line."""
        return ", ".join(f"{self.counts[kind]} {kind}" for kind in REJECTED)
