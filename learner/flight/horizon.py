"""The horizon of a flight's estimates: how many steps the search may still take.

Success means "found before the first of": the episode's step limit (150 steps to the next find in
the non-episodic task), the mission's step budget, and the battery's failsafe reserve. The battery's
steps are measured in flight: the energy left above the reserve (BATT_CAPACITY less the consumed mAh
of BATTERY_STATUS, less the reserve) over the mean energy per move flown so far. Where neither the
budget nor the battery is the nearer limit, the horizon is the episode's, as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

RESERVE_PARAMS = ("BATT_CAPACITY", "BATT_LOW_MAH", "BATT_LOW_VOLT", "BATT_FS_LOW_ACT")
VOLT_RESERVE_SHARE = 0.2
"""Share of BATT_CAPACITY left when a voltage failsafe trips: the default BATT_LOW_VOLT (14.6 V on a 4S
LiPo) trips with about 20 % left at hover current (a sagging pack trips it earlier, an idle one later)."""
MIN_MOVES_MEASURED = 3
"""Moves flown before the energy per move is trusted (BATTERY_STATUS comes once a simulated second)."""


@dataclass(frozen=True)
class BatteryReserve:
    """Where the vehicle's low-battery failsafe trips, from its BATT_* parameters (NaN capacity: unknown)."""

    capacity_mah: float = math.nan
    low_mah: float = 0.0
    low_volt: float = 0.0
    low_action: int = 2
    """BATT_FS_LOW_ACT: 0 only reports the low level (the search goes on), 1 lands, 2 returns home."""

    @classmethod
    def from_params(cls, values: dict[str, float]) -> BatteryReserve:
        """From read parameters (missing ones: capacity unknown, failsafe levels off)."""
        return cls(values.get("BATT_CAPACITY", math.nan), values.get("BATT_LOW_MAH", 0.0),
                   values.get("BATT_LOW_VOLT", 0.0), int(values.get("BATT_FS_LOW_ACT", 2)))

    @property
    def reserve_mah(self) -> float:
        """The charge the failsafe keeps: BATT_LOW_MAH, or with a voltage failsafe a share of the capacity if more.

        A low level that only reports (BATT_FS_LOW_ACT 0) keeps nothing from the search: the pack's whole charge counts.
        """
        if self.low_action == 0:
            return 0.0
        volt = VOLT_RESERVE_SHARE * self.capacity_mah if self.low_volt > 0 and math.isfinite(self.capacity_mah) else 0.0
        return max(self.low_mah, volt)

    def above_reserve(self, consumed_mah: float) -> float:
        """mAh left before the failsafe trips after `consumed_mah` (NaN when the capacity or consumption is unknown)."""
        if not (math.isfinite(self.capacity_mah) and math.isfinite(consumed_mah)):
            return math.nan
        return self.capacity_mah - consumed_mah - self.reserve_mah


@dataclass
class MoveCosts:
    """Running means of what a move costs in flight: simulated seconds and mAh."""

    moves: int = 0
    seconds: float = 0.0
    mah_moves: int = 0
    mah: float = 0.0

    def record(self, seconds: float, mah: float) -> None:
        """One flown move's simulated duration and consumed charge (NaN when BATTERY_STATUS was not heard)."""
        self.moves += 1
        self.seconds += seconds
        if math.isfinite(mah):
            self.mah_moves += 1
            self.mah += mah

    @property
    def seconds_per_move(self) -> float:
        """Mean simulated seconds per move (0 before the first)."""
        return self.seconds / self.moves if self.moves else 0.0

    @property
    def mah_per_move(self) -> float:
        """Mean mAh per move (NaN until MIN_MOVES_MEASURED moves were measured, or when none cost anything)."""
        if self.mah_moves < MIN_MOVES_MEASURED or self.mah <= 0:
            return math.nan
        return self.mah / self.mah_moves


def battery_steps_left(reserve: BatteryReserve, consumed_mah: float, costs: MoveCosts) -> int | None:
    """Moves the pack allows before its failsafe reserve (None when that cannot be told yet)."""
    left, per_move = reserve.above_reserve(consumed_mah), costs.mah_per_move
    if not (math.isfinite(left) and math.isfinite(per_move)):
        return None
    return max(0, int(left // per_move))


@dataclass(frozen=True)
class Horizon:
    """The steps a decision's estimates look ahead, and which limit set them."""

    steps_left: int
    budget_limited: bool = False
    battery_limited: bool = False


def horizon(episode_left: int, budget_left: int | None = None, battery_left: int | None = None) -> Horizon:
    """The least of the three (at least 1); a limit is named only when it is nearer than the episode's."""
    budget = budget_left is not None and budget_left < episode_left
    battery = battery_left is not None and battery_left < episode_left
    nearest = min([episode_left] + [v for v in (budget_left, battery_left) if v is not None])
    return Horizon(max(1, nearest), budget and budget_left == nearest, battery and battery_left == nearest)
