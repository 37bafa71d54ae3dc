"""The simulated battery: a 4S LiPo pack drained by the current the F450's motors draw in JSBSim.

Two sides, as on a real vehicle:
- the PACK (the simulation's truth, ArduPilot's SITL::Battery): its charge in Ah, its resting
  voltage read off a LiPo discharge curve at that charge, and the sag under load (current times the
  internal resistance, SIM_BATT_RES_OHM). SIM_BATT_CAP_AH is its capacity (0 = unlimited: the
  voltage is then SIM_BATT_VOLTAGE, constant, as in ArduPilot's SITL); setting SIM_BATT_VOLTAGE or
  SIM_BATT_CAP_AH re-initialises the charge from SIM_BATT_VOLTAGE as a resting voltage, which is how a
  test starts with a nearly empty pack (ArduPilot's autotest BatteryFailsafe sets SIM_BATT_VOLTAGE);
- the MONITOR (the power module the autopilot reads): the voltage and current above, the consumed
  mAh it integrates from that current, and the remaining percentage it reckons from BATT_CAPACITY
  (not from the pack's own charge: like ArduPilot's monitor it does not know when a pack was swapped
  or re-initialised).

Current: each motor's ESC draws duty x motor current from the pack, so the pack's current is the
sum over the motors of (throttle x MOTOR_V x motor current) / pack voltage, the motors' currents
being JSBSim's brushless-motor model (`propulsion/engine[i]/current-amperes`), plus AVIONICS_A.
JSBSim feeds its motors MOTOR_V whatever the pack's voltage: thrust does not fade as the pack sags
(a documented simplification).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

CELLS = 4
FULL_V = 4.2 * CELLS
"""A full 4S pack, resting (16.8 V)."""
CURVE = ((0.0, 3.27), (5.0, 3.61), (10.0, 3.69), (15.0, 3.71), (20.0, 3.73), (25.0, 3.75), (30.0, 3.77),
         (35.0, 3.79), (40.0, 3.80), (45.0, 3.82), (50.0, 3.84), (55.0, 3.85), (60.0, 3.87), (65.0, 3.91),
         (70.0, 3.95), (75.0, 3.98), (80.0, 4.02), (85.0, 4.08), (90.0, 4.11), (95.0, 4.15), (100.0, 4.20))
"""Resting volts per cell against charge left (percent): the usual published LiPo discharge curve."""
_CURVE_PCTS = tuple(p for p, _ in CURVE)
AVIONICS_A = 0.4
"""Current of the flight controller, GPS and radio (drawn armed or not)."""
MOTOR_V = 14.63
"""The supply voltage of JSBSim's DJI E305 motor model (`maxvolts`): a motor at throttle t sees t x MOTOR_V."""
DEFAULT_CAP_AH = 3.3
DEFAULT_RES_OHM = 0.03
"""A 4S 3300 mAh 30C pack: about 5 mOhm a cell plus wiring and connectors."""


def resting_voltage(charge_pct: float) -> float:
    """Pack voltage at rest with `charge_pct` percent left (linear between the curve's points)."""
    pct = min(max(charge_pct, 0.0), 100.0)
    i = bisect.bisect_left(_CURVE_PCTS, pct)
    if i == 0:
        return CURVE[0][1] * CELLS
    (p0, v0), (p1, v1) = CURVE[i - 1], CURVE[i]
    return CELLS * (v0 + (v1 - v0) * (pct - p0) / (p1 - p0))


def charge_at(voltage: float) -> float:
    """Charge left (percent) of a pack resting at `voltage`: the curve read backwards."""
    cell = voltage / CELLS
    if cell <= CURVE[0][1]:
        return 0.0
    for (p0, v0), (p1, v1) in zip(CURVE, CURVE[1:]):
        if cell <= v1:
            return p0 + (p1 - p0) * (cell - v0) / (v1 - v0)
    return 100.0


@dataclass
class Battery:
    """The pack and its monitor; `update` integrates one control step."""

    capacity_mah: float = 3300.0
    """The monitor's idea of the capacity (BATT_CAPACITY): what remaining_pct is reckoned against."""
    consumed_mah: float = 0.0
    current_a: float = 0.0
    pack_capacity_ah: float = DEFAULT_CAP_AH
    """The pack's true capacity (SIM_BATT_CAP_AH); 0 = unlimited, constant voltage."""
    resistance_ohm: float = DEFAULT_RES_OHM
    set_voltage: float = FULL_V
    """SIM_BATT_VOLTAGE: the resting voltage the pack was (re)started at."""
    remaining_ah: float = field(default=DEFAULT_CAP_AH)
    """The pack's charge left (truth)."""
    _rest: tuple[float, float, float] = field(default=(-1.0, -1.0, 0.0), init=False, repr=False, compare=False)
    """(remaining_ah, pack_capacity_ah, resting voltage) of the last curve lookup."""

    def resting_v(self) -> float:
        """The pack's resting voltage at its charge (looked up again only when the charge changed)."""
        at_ah, at_cap, v = self._rest
        if at_ah != self.remaining_ah or at_cap != self.pack_capacity_ah:
            v = resting_voltage(self.pack_charge_pct)
            self._rest = (self.remaining_ah, self.pack_capacity_ah, v)
        return v

    def restart(self, set_voltage: float, pack_capacity_ah: float) -> None:
        """SIM_BATT_VOLTAGE / SIM_BATT_CAP_AH changed: the charge becomes what a pack resting at that voltage holds."""
        self.set_voltage = set_voltage
        self.pack_capacity_ah = pack_capacity_ah
        self.remaining_ah = pack_capacity_ah * charge_at(set_voltage) / 100.0

    @property
    def pack_charge_pct(self) -> float:
        """The pack's true charge left, percent (100 for an unlimited pack)."""
        if self.pack_capacity_ah <= 0.0:
            return 100.0
        return 100.0 * self.remaining_ah / self.pack_capacity_ah

    @property
    def voltage_v(self) -> float:
        """Pack voltage under the present load (SIM_BATT_VOLTAGE, constant, for an unlimited pack)."""
        if self.pack_capacity_ah <= 0.0:
            return self.set_voltage
        return max(0.0, self.resting_v() - self.resistance_ohm * self.current_a)

    @property
    def remaining_pct(self) -> float:
        """Charge left as the monitor reckons it from BATT_CAPACITY and the consumed mAh, percent."""
        return max(0.0, 100.0 * (1.0 - self.consumed_mah / self.capacity_mah))

    def update(self, motor_amps_x_throttle: float, dt: float) -> None:
        """Draw for dt seconds; `motor_amps_x_throttle` is the sum over the motors of throttle x motor current (A)."""
        v = self.voltage_v if self.pack_capacity_ah <= 0.0 else self.resting_v()
        motors = MOTOR_V * max(motor_amps_x_throttle, 0.0) / max(v - self.resistance_ohm * self.current_a, 1.0)
        self.current_a = AVIONICS_A + motors
        used_ah = self.current_a * dt / 3600.0
        self.consumed_mah += used_ah * 1000.0
        if self.pack_capacity_ah > 0.0:
            self.remaining_ah = max(0.0, self.remaining_ah - used_ah)
            self.resting_v()  # the one curve lookup per draw: voltage_v reads it until the next
