"""The battery failsafe levels, as ArduPilot's AP_BattMonitor decides them (safety.py reacts to them).

A level (low, then critical) is reached when the measured voltage stays below BATT_LOW_VOLT /
BATT_CRT_VOLT for BATT_LOW_TIMER seconds, or at once when less than BATT_LOW_MAH / BATT_CRT_MAH is
left of BATT_CAPACITY. Levels are checked only while armed, only ever rise, and are announced once:
"Battery 1 is low 14.58V used 2640 mAh", as ArduCopter words it. As in ArduPilot, only a reboot
clears them (the pre-arm check "Battery failsafe" refuses to arm a vehicle that had one).
Timed in SIMULATED seconds: the pack drains in simulated time.
"""

from __future__ import annotations

from dataclasses import dataclass

NONE, LOW, CRITICAL = 0, 1, 2
NAMES = {LOW: "low", CRITICAL: "critical"}
# BATT_FS_LOW_ACT / BATT_FS_CRT_ACT, ArduCopter's numbers (its 3-7, SmartRTL, terminate and brake, are not offered)
ACTION_NONE = 0
ACTION_LAND = 1
ACTION_RTL = 2


@dataclass
class BatteryFailsafeConfig:
    """The BATT_* failsafe parameters."""

    low_volt: float = 14.6
    """About 20 % left at hover current (autopilot/sitl/battery.py's curve, 12 A, 0.03 Ohm)."""
    crt_volt: float = 14.2
    """About 7 % left."""
    low_mah: float = 0.0
    crt_mah: float = 0.0
    timer_s: float = 10.0
    capacity_mah: float = 3300.0
    low_action: int = ACTION_RTL
    crt_action: int = ACTION_LAND

    @classmethod
    def from_params(cls, params) -> "BatteryFailsafeConfig":
        """Read the BATT_* parameters."""
        p = params.get
        return cls(p("BATT_LOW_VOLT"), p("BATT_CRT_VOLT"), p("BATT_LOW_MAH"), p("BATT_CRT_MAH"), p("BATT_LOW_TIMER"),
                   p("BATT_CAPACITY"), int(p("BATT_FS_LOW_ACT")), int(p("BATT_FS_CRT_ACT")))

    def action(self, level: int) -> int:
        """The action configured for a level."""
        return self.crt_action if level == CRITICAL else self.low_action

    def inverted(self) -> bool:
        """True when critical is set at or above low (ArduPilot refuses to arm so)."""
        return 0 < self.low_volt <= self.crt_volt


class BatteryFailsafe:
    """Tracks the failsafe level; `check` returns the new level when it rises."""

    def __init__(self, config: BatteryFailsafeConfig | None = None) -> None:
        self.config = config or BatteryFailsafeConfig()
        self.level = NONE
        self._below_since: dict[int, float] = {}

    def _voltage_level(self, voltage: float, now_s: float) -> int:
        c = self.config
        if (c.low_volt <= 0 or voltage >= c.low_volt) and (c.crt_volt <= 0 or voltage >= c.crt_volt):
            self._below_since.clear()  # the common case at 10 Hz: above both limits
            return NONE
        out = NONE
        for level, limit in ((LOW, c.low_volt), (CRITICAL, c.crt_volt)):
            if limit > 0 and voltage < limit:
                start = self._below_since.setdefault(level, now_s)
                if c.timer_s > 0 and now_s - start >= c.timer_s:
                    out = level
            else:
                self._below_since.pop(level, None)
        return out

    def _capacity_level(self, consumed_mah: float) -> int:
        c = self.config
        left = c.capacity_mah - consumed_mah
        if c.crt_mah > 0 and left < c.crt_mah:
            return CRITICAL
        if c.low_mah > 0 and left < c.low_mah:
            return LOW
        return NONE

    def check(self, voltage: float, consumed_mah: float, now_s: float, armed: bool) -> int | None:
        """The level reached now if it is higher than before (armed only), else None."""
        if not armed:
            self._below_since.clear()
            return None
        level = max(self._voltage_level(voltage, now_s), self._capacity_level(consumed_mah))
        if level <= self.level:
            return None
        self.level = level
        return level

    @staticmethod
    def text(level: int, voltage: float, consumed_mah: float) -> str:
        """ArduCopter's announcement of a level."""
        return f"Battery 1 is {NAMES[level]} {voltage:.2f}V used {consumed_mah:.0f} mAh"
