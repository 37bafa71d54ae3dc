"""The GCS failsafe: loss of the ground station's heartbeat, timed on the WALL clock.

Why wall clock: the simulation may run 100x faster than real time; measured in simulation
seconds, a heartbeat sent once a real second would look like one every 100 s and trip the
failsafe constantly (design.md, "Two clocks"). The clock is injectable so tests can drive it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

ACTION_NONE = 0
ACTION_RTL = 1
ACTION_LAND = 5
ACTION_BRAKE_LAND = 7


@dataclass
class FailsafeConfig:
    """FS_GCS_* parameters."""

    action: int = ACTION_BRAKE_LAND
    timeout_s: float = 5.0
    hold_s: float = 3.0

    @classmethod
    def from_params(cls, params) -> "FailsafeConfig":
        """Read the FS_GCS_* parameters."""
        p = params.get
        return cls(int(p("FS_GCS_ENABLE")), p("FS_GCS_TIMEOUT"), p("FS_GCS_HOLD"))


class GcsFailsafe:
    """Tracks the last GCS heartbeat; `check()` reports the transition into / out of failsafe."""

    def __init__(self, config: FailsafeConfig | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config or FailsafeConfig()
        self.clock = clock
        self.last_heartbeat: float | None = None
        self.active = False

    def heartbeat(self, wall_time_s: float | None = None) -> None:
        """Record a GCS heartbeat (at wall time `wall_time_s`, default now)."""
        self.last_heartbeat = self.clock() if wall_time_s is None else wall_time_s

    def seconds_since_heartbeat(self) -> float | None:
        """Wall seconds since the last heartbeat, None if none was ever received."""
        if self.last_heartbeat is None:
            return None
        return self.clock() - self.last_heartbeat

    def check(self) -> str | None:
        """'lost' when the failsafe triggers, 'regained' when heartbeats return, else None.

        Like ArduPilot, the failsafe only watches a GCS that has been seen at least once.
        """
        if self.config.action == ACTION_NONE or self.last_heartbeat is None:
            if self.active:
                self.active = False
                return "regained"
            return None
        lost = self.clock() - self.last_heartbeat > self.config.timeout_s
        if lost and not self.active:
            self.active = True
            return "lost"
        if not lost and self.active:
            self.active = False
            return "regained"
        return None
