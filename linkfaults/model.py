"""The fault model of one relay direction: what happens to each datagram, decided by a seeded generator.

Per datagram, in this order: lost (probability `loss`); else corrupted (`corrupt`: 1 to 3 random
bytes XOR-ed with a non-zero value), duplicated (`duplicate`: a second copy right after the
first) and held back for reordering (`reorder`: it is delivered right after the next datagram of
its direction, or, if none comes within REORDER_HOLD_S, late on its own). Every datagram is
delayed by `latency` plus a uniform jitter in [-jitter, +jitter] (never below zero).

Jitter does not reorder: the link is a FIFO, a datagram is never due before the one received
ahead of it (netem reorders on jitter; here only `reorder` does, so the counts say what happened).

Every datagram takes the same number of draws from the direction's generator whatever happens to
it, so the fate of the n-th datagram depends only on (seed, direction, n), not on the traffic
before it; the corrupted bytes come from a second generator of their own.
"""

from __future__ import annotations

import random
from dataclasses import asdict, dataclass, field

from protocol.errors import XdroneError

REORDER_HOLD_S = 0.2
"""Wall-clock seconds (beyond the latency) a held-back datagram waits for a later one to overtake it."""
MAX_DELAY_S = 10.0
"""Largest latency and jitter accepted (a link slower than this is a dead link, use --loss 100)."""
CORRUPT_BYTES = (1, 3)
"""How many bytes of a corrupted datagram are flipped (inclusive range)."""
DIRECTIONS = ("forward", "back")
"""forward: from whoever talks to the relay's listening end, to its target; back: the answers."""


@dataclass(frozen=True)
class FaultConfig:
    """The faults of a link; rates are probabilities in [0, 1] per datagram, times in seconds."""

    loss: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder", "corrupt"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise XdroneError(f"{name} must be a percentage in [0, 100], got {v * 100:g}")
        for name in ("latency_s", "jitter_s"):
            v = getattr(self, name)
            if not 0.0 <= v <= MAX_DELAY_S:
                raise XdroneError(f"{name[:-2]} must be in [0, {MAX_DELAY_S:g}] s, got {v:g} s")

    @property
    def active(self) -> bool:
        """Whether any fault is configured (a relay without faults only forwards)."""
        return any((self.loss, self.latency_s, self.jitter_s, self.duplicate, self.reorder, self.corrupt))

    def describe(self) -> str:
        """One line for logs: 'loss 20 %, latency 100 ms +- 20 ms, ...'."""
        parts = [f"loss {self.loss * 100:g} %", f"latency {self.latency_s * 1000:g} ms +- {self.jitter_s * 1000:g} ms"]
        for name in ("duplicate", "reorder", "corrupt"):
            if getattr(self, name):
                parts.append(f"{name} {getattr(self, name) * 100:g} %")
        return ", ".join(parts) + f", seed {self.seed}"


def parse_percent(text: str | float, name: str) -> float:
    """'20', '20%' or 20 -> 0.2; XdroneError naming the option otherwise."""
    raw = text.strip().rstrip("%").strip() if isinstance(text, str) else text
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise XdroneError(f"{name} must be a percentage such as 20, got {text!r}") from None
    if not 0.0 <= value <= 100.0:  # also refuses NaN
        raise XdroneError(f"{name} must be a percentage in [0, 100], got {text!r}")
    return value / 100.0


def parse_duration(text: str | float, name: str) -> float:
    """'100ms', '0.1s' or a bare number of milliseconds -> seconds; XdroneError naming the option otherwise."""
    scale = 1e-3
    raw: str | float = text
    if isinstance(text, str):
        raw = text.strip().lower()
        if raw.endswith("ms"):
            raw = raw[:-2]
        elif raw.endswith("s"):
            raw, scale = raw[:-1], 1.0
    if isinstance(raw, bool):
        raise XdroneError(f"{name} must be a duration such as 100ms or 0.1s, got {text!r}")
    try:
        value = float(raw) * scale
    except (TypeError, ValueError):
        raise XdroneError(f"{name} must be a duration such as 100ms or 0.1s, got {text!r}") from None
    if not 0.0 <= value <= MAX_DELAY_S:  # also refuses NaN and inf
        raise XdroneError(f"{name} must be a duration in [0, {MAX_DELAY_S:g} s], got {text!r}")
    return value


@dataclass
class Counts:
    """What one direction did: datagrams received, dropped, duplicated, reordered, corrupted, sent."""

    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    corrupted: int = 0
    sent: int = 0
    held_late: int = 0
    """Held back for reordering, but nothing overtook it within REORDER_HOLD_S: delivered late instead."""

    def as_dict(self) -> dict:
        """Plain dict for the stats JSON: counts per direction under "in" and "out"."""
        d = asdict(self)
        received, sent = d.pop("received"), d.pop("sent")
        return {"in": received, **d, "out": sent}


@dataclass
class _Held:
    data: bytes
    until: float


@dataclass
class DirectionFaults:
    """The fault model of one direction of one link; `schedule` and `expire` return (due, datagram) pairs."""

    config: FaultConfig
    direction: str = "forward"
    counts: Counts = field(default_factory=Counts)

    def __post_init__(self) -> None:
        # String seeds are hashed with SHA-512 by `random`: the same on every run and machine.
        self._rng = random.Random(f"xdrone-relay/{self.config.seed}/{self.direction}")
        self._bytes_rng = random.Random(f"xdrone-relay/{self.config.seed}/{self.direction}/corrupt")
        self._last_due = float("-inf")
        self._held: _Held | None = None

    def _due(self, now: float, u: float) -> float:
        c = self.config
        due = max(now + c.latency_s + (2.0 * u - 1.0) * c.jitter_s, now)
        due = max(due, self._last_due)  # FIFO: never ahead of the datagram received before it
        self._last_due = due
        return due

    def _corrupt(self, data: bytes) -> bytes:
        buf = bytearray(data)
        if not buf:
            return data
        k = min(self._bytes_rng.randint(*CORRUPT_BYTES), len(buf))
        for pos in self._bytes_rng.sample(range(len(buf)), k):  # distinct bytes: a second flip cannot undo one
            buf[pos] ^= self._bytes_rng.randint(1, 255)
        return bytes(buf)

    def schedule(self, data: bytes, now: float) -> list[tuple[float, bytes]]:
        """Decide the fate of one datagram received at `now`: the (due, bytes) deliveries it makes."""
        c, n = self.config, self.counts
        n.received += 1
        u_loss, u_corrupt, u_dup, u_reorder, u_jitter = (self._rng.random() for _ in range(5))
        if u_loss < c.loss:
            n.dropped += 1
            return []
        if u_corrupt < c.corrupt:
            data = self._corrupt(data)
            n.corrupted += 1
        copies = [data, data] if u_dup < c.duplicate else [data]
        n.duplicated += len(copies) - 1
        held_now = u_reorder < c.reorder and self._held is None
        if held_now:
            # Held back: the next datagram of this direction overtakes it (or it goes late, alone).
            self._held = _Held(copies.pop(0), now + c.latency_s + c.jitter_s + REORDER_HOLD_S)
            if not copies:
                return []
        due = self._due(now, u_jitter)
        out = [(due, d) for d in copies]
        if self._held is not None and not held_now:
            out.append((due, self._held.data))
            self._held = None
            n.reordered += 1
        n.sent += len(out)
        return out

    def expire(self, now: float) -> list[tuple[float, bytes]]:
        """A held-back datagram that nothing overtook in time: delivered now, late."""
        h = self._held
        if h is None or now < h.until:
            return []
        self._held = None
        self.counts.held_late += 1
        self.counts.sent += 1
        self._last_due = max(self._last_due, now)
        return [(now, h.data)]

    @property
    def next_expiry(self) -> float | None:
        """When `expire` will next have something to release (None when nothing is held)."""
        return None if self._held is None else self._held.until
