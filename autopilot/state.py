"""The flight state the autopilot's parts share: arming, landing, the estimate and the setpoint."""

from __future__ import annotations

from dataclasses import dataclass, field

from autopilot.control import Setpoint


@dataclass
class Home:
    """The home position: the local origin (the square's south-west corner)."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float


@dataclass
class FlightState:
    """One vehicle's mutable state; the flight loop writes the estimate, commands and modes the rest."""

    sp: Setpoint = field(default_factory=lambda: Setpoint(motors_off=True))
    """What the modes ask of the controller (one object for the vehicle's life)."""
    armed: bool = False
    landed: bool = True
    est_pos: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """The estimator's position list as of the last control step (NED, m)."""
    est_vel: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    est_att: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """AHRS roll, pitch, yaw, rad."""
    gyro: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sticks: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """The last (roll, pitch, yaw, throttle) outputs."""
    guided_yaw: float = 0.0
    """The heading setpoints hold (set by a GUIDED target's yaw)."""
    idle_s: float = 0.0
    """Time armed and idle on the ground (the auto-disarm clock)."""
