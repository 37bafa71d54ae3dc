"""The simulated battery: a 4S LiPo whose voltage follows the charge used and whose current follows throttle."""

from __future__ import annotations

from dataclasses import dataclass

V_EMPTY, V_SPAN = 13.2, 3.6
"""4S pack: 3.3 V a cell empty, 4.2 V full (13.2 + 3.6 = 16.8 V)."""
SAG_V_PER_A = 0.01
"""Voltage lost per ampere drawn (the pack's internal resistance, ohms)."""
IDLE_A = 0.4
"""Current of the electronics with the motors stopped."""
MOTOR_A = 60.0
"""Current at full throttle (it grows with throttle squared, as propeller power does)."""


@dataclass
class Battery:
    """A simple 4S LiPo: voltage sags linearly with the charge used; current follows throttle."""

    capacity_mah: float = 3300.0
    consumed_mah: float = 0.0
    current_a: float = 0.0

    @property
    def remaining_pct(self) -> float:
        """Charge left, percent."""
        return max(0.0, 100.0 * (1.0 - self.consumed_mah / self.capacity_mah))

    @property
    def voltage_v(self) -> float:
        """Pack voltage (16.8 V full, 13.2 V empty, minus a little sag under load)."""
        return V_EMPTY + V_SPAN * self.remaining_pct / 100.0 - SAG_V_PER_A * self.current_a

    def update(self, throttle: float, armed: bool, dt: float) -> None:
        """Integrate the consumption over dt seconds."""
        self.current_a = (IDLE_A + MOTOR_A * throttle * throttle) if armed else IDLE_A
        self.consumed_mah += self.current_a * dt / 3.6  # A*s -> mAh
