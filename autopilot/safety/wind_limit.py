"""The takeoff wind limit: the mean wind the vehicle measures, and the refusal above TKOFF_WIND_MAX.

The F450 holds its position in far stronger steady wind than it can take off in: lifting off, it
is blown downwind before its integrators have caught up, and the lean it then needs to recover
grows quickly (docs/faults/weather.md, 16 takeoffs each with 3 m/s gusts: at most 25 degrees at
10 m/s, 29 at 12, the 30 degree ANGLE_MAX at 14, and at 16 m/s one turned over). So a takeoff is
refused, with a reason, above TKOFF_WIND_MAX (10 m/s: the strongest wind measured whose worst
takeoff keeps 5 degrees in hand) rather than tried.

The wind is the simulated aircraft's (hal.Aircraft.wind_ne: what a wind vane on the vehicle reads,
as ArduPilot's SITL wind vane backend reads the simulator's wind), averaged over MEAN_TAU_S of
simulated time so that one gust neither refuses nor allows a takeoff.
"""

from __future__ import annotations

import math

MEAN_TAU_S = 10.0
"""Time constant of the mean wind (a 10 s average, as weather reports give the sustained wind)."""


class WindMonitor:
    """A running mean of the wind speed; `refusal` says why a takeoff must not start now."""

    def __init__(self) -> None:
        self.mean_mps: float | None = None

    def update(self, wind_n: float, wind_e: float, dt: float) -> None:
        """Fold one reading of the horizontal wind (m/s) taken dt seconds after the last one."""
        speed = math.hypot(wind_n, wind_e)
        if self.mean_mps is None or not math.isfinite(self.mean_mps):
            self.mean_mps = speed
            return
        a = min(1.0, max(dt, 0.0) / MEAN_TAU_S)
        self.mean_mps += a * (speed - self.mean_mps)

    def refusal(self, limit_mps: float, what: str = "Takeoff") -> str | None:
        """None when a takeoff may start, else the reason (the limit 0 means no limit)."""
        mean = self.mean_mps
        if limit_mps <= 0 or mean is None or mean <= limit_mps:
            return None
        return f"{what}: wind {mean:.1f} m/s > TKOFF_WIND_MAX {limit_mps:g} m/s"  # within STATUSTEXT's 50
