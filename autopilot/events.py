"""How the vehicle tells the world: tiny events, and STATUSTEXT with a log of recent ones."""

from __future__ import annotations

from typing import Callable

from autopilot.mav_enums import SEV_WARNING, CommandResult, Result

LOG_KEEP = 500
"""statustext_log holds at most this many texts; the oldest LOG_DROP go at once (not one per text)."""
LOG_DROP = 100


class Hook:
    """A tiny event: connect(fn), disconnect(fn), and call it to emit."""

    def __init__(self) -> None:
        self._fns: list[Callable] = []

    def connect(self, fn: Callable) -> Callable:
        """Subscribe fn; returns it (usable as a decorator)."""
        self._fns.append(fn)
        return fn

    def disconnect(self, fn: Callable) -> None:
        """Unsubscribe fn."""
        if fn in self._fns:
            self._fns.remove(fn)

    def __call__(self, *args) -> None:
        for fn in list(self._fns):
            fn(*args)


class StatusTexts:
    """STATUSTEXT events (MAV_SEVERITY, text), stamped with simulation time in `log`."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self.clock = clock
        self.hook = Hook()
        self.log: list[tuple[float, int, str]] = []

    def send(self, severity: int, text: str) -> None:
        """Emit a STATUSTEXT event (and keep it in the log)."""
        self.log.append((self.clock(), severity, text))
        if len(self.log) > LOG_KEEP:
            del self.log[:LOG_DROP]
        self.hook(severity, text)

    def refuse(self, reason: str, result: Result = Result.DENIED, severity: int = SEV_WARNING) -> CommandResult:
        """Say why a command is refused and return the refusal."""
        self.send(severity, reason)
        return CommandResult(False, reason, result)
