"""A stop request that a signal handler can set: the one way our long-running commands stop on a signal.

A plain attribute, not threading.Event: Event.set takes a lock, and a second signal arriving inside the first
handler (a killed launcher's threads each send the kernel's PDEATHSIG) deadlocked on it for good.
"""

from __future__ import annotations

import signal
from typing import Any


class StopFlag:
    """`requested` turns True once, from a signal handler or another thread; loops poll it."""

    def __init__(self) -> None:
        self.requested = False
        self.signum: int | None = None
        """The first signal that requested the stop (None when set by a call)."""

    def set(self, *args: Any) -> None:
        """Request the stop (also usable as a signal handler: then it records the signal)."""
        if self.signum is None and args and isinstance(args[0], int):
            self.signum = args[0]
        self.requested = True

    def on_signals(self, *signals: int) -> dict[int, Any]:
        """Set the flag on each of `signals`; returns the handlers replaced (none outside the main thread)."""
        old = {}
        for sig in signals:
            try:
                old[sig] = signal.signal(sig, self.set)
            except ValueError:  # not the main thread: whoever runs us stops us itself
                pass
        return old


def restore_handlers(old: dict[int, Any]) -> None:
    """Put back the handlers `StopFlag.on_signals` replaced."""
    for sig, handler in old.items():
        signal.signal(sig, handler)
