"""The narrow interface between the autopilot and the aircraft it flies (ArduPilot's AP_HAL role).

The autopilot side reads sensors and drives outputs only through `Aircraft`; the simulated
F450 in autopilot/sitl/ implements it on top of flightsim. Nothing else of the autopilot
imports flightsim, so another airframe (or a real one) would only need another `Aircraft`.
"""

from __future__ import annotations

from typing import Protocol

Vec3 = tuple[float, float, float]


class GpsSolution(Protocol):
    """One GPS solution as the receiver reports it (local north/east besides lat/lon)."""

    time_s: float
    fix_type: int
    satellites: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    north: float
    east: float
    vn: float
    ve: float
    vd: float
    eph_m: float
    epv_m: float

    @property
    def groundspeed(self) -> float:
        """Horizontal speed, m/s."""

    @property
    def cog_deg(self) -> float:
        """Course over ground, degrees."""


class BatteryState(Protocol):
    """What the battery monitor reads."""

    consumed_mah: float
    current_a: float

    @property
    def remaining_pct(self) -> float:
        """Charge left, percent."""

    @property
    def voltage_v(self) -> float:
        """Pack voltage."""


class LocalFrame(Protocol):
    """Conversions between lat/lon/alt and the local NED frame around home."""

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
        """Geodetic point -> local (north, east, down), m."""

    def to_lla(self, north: float, east: float, down: float) -> Vec3:
        """Local NED point -> (lat deg, lon deg, alt MSL m)."""


class Aircraft(Protocol):
    """The aircraft as the autopilot sees it: sensors in, stick outputs out, time in physics ticks."""

    dt: float
    """Physics tick, s."""
    stick_rate_gain: float
    """Body rate (rad/s) per unit stick of the airframe's own rate loop (the controller scales by it)."""
    range_m: float
    """The latest mailbox range, m."""

    @property
    def geo(self) -> LocalFrame:
        """The local frame around home (the aircraft's starting point)."""

    @property
    def battery(self) -> BatteryState:
        """The battery monitor."""

    @property
    def gps(self) -> GpsSolution | None:
        """The latest GPS solution (None before the first)."""

    def run(self, ticks: int) -> None:
        """Advance the physics by `ticks` ticks."""

    def read_imu(self) -> tuple[Vec3, Vec3, Vec3]:
        """(AHRS attitude rad, gyro rad/s, specific force m/s/s in body axes)."""

    def gps_due(self, t: float) -> bool:
        """True when a GPS solution is due at simulation time t."""

    def sample_gps(self, t: float) -> tuple[GpsSolution, float]:
        """The GPS solution and barometric altitude (MSL, m) at time t (both come at the GPS rate)."""

    def sense_mailbox(self) -> None:
        """Measure the mailbox range (and count a find when the drone arrives over one)."""

    def on_ground(self) -> bool:
        """True while the gear carries the aircraft."""

    def actuate(self, sticks: tuple[float, float, float, float], armed: bool, dt: float) -> None:
        """Apply (roll, pitch, yaw, throttle) stick outputs for the next dt seconds (a simulation lets its
        wind and battery run on with them)."""

    def wind_ne(self) -> tuple[float, float]:
        """Air velocity north, east (m/s): what the airspeed is reckoned against."""

    def baro(self) -> tuple[float, float]:
        """(pressure hPa, temperature degC) of the latest barometer sample."""

    @property
    def range_max_m(self) -> float:
        """The range sensor's maximum, m."""

    @property
    def finds(self) -> int:
        """Mailboxes found so far."""
