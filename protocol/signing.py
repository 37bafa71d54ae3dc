"""MAVLink 2 signing for every process (vehicle, station, pilot): the key, the clock, the checks.

The key is SHA-256 of the passphrase, exactly as MAVProxy's `signing setup PASSPHRASE` derives it
(MAVProxy/modules/mavproxy_signing.py: `hashlib.sha256(passphrase.encode("ascii")).digest()`),
so `xdrone vehicle --signing PASS` and a MAVProxy user who typed `signing setup PASS` share it.

Signing itself is pymavlink's (`MAVLink.signing`: secret_key, link_id, timestamp, sign_outgoing,
allow_unsigned_callback); this module adds two things pymavlink lacks:

- `MonotonicSigning`: a timestamp that never falls behind this process's monotonic clock
  (10 µs units since 2015-01-01, as the MAVLink spec and ArduPilot count). pymavlink only adds
  1 per packet, so a quiet link falls behind real time and a peer that meets it as a new stream
  refuses it as more than a minute old (MAVProxy works round this in its idle task).
- `CheckedMAVLink`: the incoming check in the order of the MAVLink C library
  (`mavlink_signature_check`): signature first, then the timestamp. pymavlink records a stream's
  timestamp *before* it compares the signature, so one forged packet with a far-future
  timestamp would lock a genuine sender out as "replayed"; and it reports every rejection as
  "Invalid signature". Here a rejection says why: `Invalid signature: unsigned`,
  `... bad signature` or `... replayed` (the text of the BAD_DATA message the parser returns).

The hashing is the spec's (SHA-256 over key + packet, first 6 bytes), written out once here
because the order of the checks is the point.
"""

from __future__ import annotations

import argparse
import hashlib
import time
from typing import Any

from protocol.errors import XdroneError
from protocol.mavlink import mavlink

__all__ = ["key_from_passphrase", "apply_signing", "add_signing_argument", "signing_key", "signing_timestamp",
           "MonotonicSigning", "CheckedMAVLink", "rejection_kind", "allow_unsigned", "ALLOWED_UNSIGNED", "REJECTED"]

EPOCH_2015 = 1420070400
"""Unix time of 2015-01-01, the origin of MAVLink signing timestamps."""
TICKS_PER_S = 100_000
"""Signing timestamps count 10 µs."""
NEW_STREAM_WINDOW = 6000 * 1000
"""A new stream's first timestamp may be at most this much (one minute) older than our own clock."""
ALLOWED_UNSIGNED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO})
"""What ArduPilot (GCS_Signing.cpp accept_list) and MAVProxy accept unsigned: the radios' own reports."""

UNSIGNED, BAD_SIGNATURE, REPLAYED = "unsigned", "bad signature", "replayed"
REJECTED = (UNSIGNED, BAD_SIGNATURE, REPLAYED)
"""The kinds of rejected packet, as counted and reported."""
REJECT_PREFIX = "Invalid signature"
"""pymavlink's reason for a packet the signing check refused (BAD_DATA.reason)."""

# One clock for the process: wall time at import, advanced by the monotonic clock (a wall-clock
# step backwards, e.g. NTP, must not make our timestamps go backwards).
_OFFSET = max(time.time() - EPOCH_2015, 0.0) - time.monotonic()
_monotonic = time.monotonic


def signing_timestamp(unix_s: float | None = None) -> int:
    """Now (or `unix_s`) as a signing timestamp: 10 µs units since 2015-01-01, monotonic within the process."""
    if unix_s is None:
        return int((_monotonic() + _OFFSET) * TICKS_PER_S)
    return int((max(unix_s, EPOCH_2015) - EPOCH_2015) * TICKS_PER_S)


def check_passphrase(passphrase: str) -> str:
    """The passphrase if MAVProxy can type and hash it the same way; ValueError (one line) otherwise."""
    if not isinstance(passphrase, str) or not passphrase:
        raise ValueError("the signing passphrase is empty")
    if not passphrase.isascii() or not passphrase.isprintable():
        raise ValueError("the signing passphrase must be printable ASCII (MAVProxy hashes it as ASCII)")
    if any(c.isspace() for c in passphrase):
        raise ValueError("the signing passphrase must not contain spaces (MAVProxy's `signing setup` takes one word)")
    return passphrase


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte key of a passphrase: SHA-256 of its ASCII bytes, as MAVProxy's `signing setup`."""
    return hashlib.sha256(check_passphrase(passphrase).encode("ascii")).digest()


class MonotonicSigning(mavlink.MAVLinkSigning):
    """pymavlink's signing state whose timestamp never lags this process's clock (see the module text)."""

    def __init__(self) -> None:
        self._stamp = 0
        super().__init__()

    @property
    def timestamp(self) -> int:  # read by pymavlink twice per signed packet: kept cheap
        now = int((_monotonic() + _OFFSET) * TICKS_PER_S)
        return self._stamp if self._stamp > now else now

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._stamp = int(value)


class CheckedMAVLink(mavlink.MAVLink):
    """pymavlink's codec with the C library's order of signature checks and a reason for each rejection."""

    signing_status = UNSIGNED

    def decode(self, msgbuf: bytearray) -> Any:
        self.signing_status = UNSIGNED  # check_signature overrides it for a signed packet
        try:
            return super().decode(msgbuf)
        except mavlink.MAVError as exc:
            if self.signing.secret_key is not None and str(getattr(exc, "message", exc)) == REJECT_PREFIX:
                raise mavlink.MAVError(f"{REJECT_PREFIX}: {self.signing_status}") from None
            raise

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        signing = self.signing
        expected = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if expected != bytes(msgbuf[-6:]):
            self.signing_status = BAD_SIGNATURE
            return False
        low, high = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        stamp = low + (high << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = signing.stream_timestamps.get(stream)
        if (stamp <= last) if last is not None else (stamp + NEW_STREAM_WINDOW < signing.timestamp):
            self.signing_status = REPLAYED  # not newer than the stream's last, or a new stream a minute old
            return False
        signing.stream_timestamps[stream] = stamp
        signing.timestamp = max(signing.timestamp, stamp)
        self.signing_status = "ok"
        return True


def rejection_kind(msg: Any) -> str | None:
    """For a BAD_DATA the signing check produced: UNSIGNED, BAD_SIGNATURE or REPLAYED; None otherwise."""
    if msg is None or msg.get_type() != "BAD_DATA":
        return None
    reason = str(getattr(msg, "reason", ""))
    if not reason.startswith(REJECT_PREFIX + ": "):
        return None
    kind = reason[len(REJECT_PREFIX) + 2:]
    return kind if kind in REJECTED else None


def allow_unsigned(mav: Any, msg_id: int) -> bool:
    """pymavlink's allow_unsigned_callback: True for RADIO_STATUS and RADIO only."""
    return msg_id in ALLOWED_UNSIGNED


def apply_signing(mav: Any, key: bytes | None, link_id: int = 0, sign_outgoing: bool = True,
                  signing: MonotonicSigning | None = None) -> Any:
    """Sign what `mav` sends and accept only correctly signed messages (RADIO_STATUS/RADIO excepted).

    `mav` is a pymavlink MAVLink object or a mavutil connection; `key` None leaves it unchanged.
    `signing` shares one incoming state (stream timestamps) between several codecs, as ArduPilot
    shares its streams between channels. Returns the signing state.
    """
    mav = getattr(mav, "mav", mav)
    if key is None:
        return mav.signing
    if len(key) != 32:
        raise ValueError(f"a MAVLink signing key has 32 bytes, got {len(key)}")
    if type(mav) is mavlink.MAVLink:  # same object and state, our checks (CheckedMAVLink adds methods only)
        mav.__class__ = CheckedMAVLink
    state = signing or MonotonicSigning()
    state.secret_key = bytes(key)
    state.link_id = int(link_id) & 0xFF
    state.sign_outgoing = sign_outgoing
    state.allow_unsigned_callback = allow_unsigned
    mav.signing = state
    return state


def add_signing_argument(parser: argparse.ArgumentParser) -> None:
    """`--signing PASSPHRASE` (MAVLink 2 signing with the key MAVProxy's `signing setup PASSPHRASE` makes)."""
    parser.add_argument("--signing", metavar="PASSPHRASE", default=None,
                        help="MAVLink 2 signing: sign every message and accept only messages signed with the key "
                             "SHA-256(PASSPHRASE), the key MAVProxy's `signing setup PASSPHRASE` sets "
                             "(one word of printable ASCII)")


def signing_key(args: argparse.Namespace) -> bytes | None:
    """The key `--signing` gives (None without it); XdroneError naming the option when it is bad."""
    passphrase = getattr(args, "signing", None)
    if passphrase is None:
        return None
    try:
        return key_from_passphrase(passphrase)
    except ValueError as exc:
        raise XdroneError(f"--signing: {exc}") from None
