"""Wind: a steady component plus gusts (first-order Gauss-Markov), set through JSBSim's atmosphere.

The steady wind is given as ArduPilot SITL gives it: a speed and the direction it blows FROM.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class WindConfig:
    """Steady wind and gust statistics."""

    speed_mps: float = 0.0
    from_deg: float = 0.0
    """Direction the wind blows from (0 = from the north, pushing the drone south)."""
    gust_sigma_mps: float = 0.0
    """Standard deviation of each horizontal gust component."""
    gust_tau_s: float = 2.0
    """Correlation time of the gusts."""
    seed: int = 1


class Wind:
    """Evolves the wind vector; `update(dt)` returns (north, east, down) air velocity in m/s."""

    def __init__(self, config: WindConfig | None = None) -> None:
        self.config = config or WindConfig()
        self.rng = np.random.default_rng(self.config.seed)
        self.gust_n = 0.0
        self.gust_e = 0.0

    def steady_ned(self) -> tuple[float, float]:
        """The steady component as air velocity north, east (towards which the air moves)."""
        c = self.config
        a = math.radians(c.from_deg)
        return -c.speed_mps * math.cos(a), -c.speed_mps * math.sin(a)

    @property
    def active(self) -> bool:
        """True when there is any wind to apply."""
        c = self.config
        return c.speed_mps != 0.0 or c.gust_sigma_mps != 0.0 or self.gust_n != 0.0 or self.gust_e != 0.0

    def update(self, dt: float) -> tuple[float, float, float]:
        """Advance the gusts by dt and return the wind vector NED (m/s)."""
        c = self.config
        if c.gust_sigma_mps > 0.0:
            # exact discretisation of an Ornstein-Uhlenbeck process with stationary sigma
            a = math.exp(-dt / c.gust_tau_s)
            b = c.gust_sigma_mps * math.sqrt(1.0 - a * a)
            w = self.rng.standard_normal(2)
            self.gust_n = a * self.gust_n + b * float(w[0])
            self.gust_e = a * self.gust_e + b * float(w[1])
        else:
            self.gust_n = self.gust_e = 0.0
        sn, se = self.steady_ned()
        return sn + self.gust_n, se + self.gust_e, 0.0
