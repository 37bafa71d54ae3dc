"""Sensors derived from the true state with configurable noise and rates: GPS, barometer, IMU, mailbox range.

Every sensor draws from one seeded numpy Generator (through a buffered normal stream, so the
per-sample cost is a list index rather than a numpy call), which makes a run reproducible
from its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightsim.world import MailboxWorld

Vec3 = tuple[float, float, float]

GPS_FIX_NONE = 1  # GPS_FIX_TYPE_NO_FIX
GPS_FIX_3D = 3  # GPS_FIX_TYPE_3D_FIX
MIN_SATS_3D = 6


@dataclass
class SensorConfig:
    """Noise (1 sigma) and rates of the simulated sensors."""

    seed: int = 0
    gps_rate_hz: float = 5.0
    """ArduPilot SITL's default (SIM_GPS_HZ); the barometer is sampled with it."""
    gps_noise_m: float = 0.02
    """Horizontal position noise (an RTK-grade receiver; the task's moves are 1 m)."""
    gps_alt_noise_m: float = 0.05
    gps_vel_noise_mps: float = 0.02
    gps_fix_delay_s: float = 1.0
    """Simulation seconds from boot until the first 3D fix."""
    gps_satellites: int = 12
    gps_disabled: bool = False
    """A GPS dropout (ArduPilot SITL's SIM_GPS_DISABLE): the receiver delivers no fix and sees no satellites."""
    baro_noise_m: float = 0.05
    accel_noise_mps2: float = 0.05
    gyro_noise_rps: float = 0.002
    attitude_noise_rad: float = 0.001
    """Noise of the AHRS attitude solution fed to the controllers."""
    range_noise_m: float = 0.0
    """Mailbox range sensor noise; 0 = the paper's exact range."""


class NormalStream:
    """Standard normal samples drawn in blocks from a seeded Generator (cheap per sample)."""

    def __init__(self, rng: np.random.Generator, block: int = 4096) -> None:
        self.rng = rng
        self.block = block
        self._ones = iter(())
        self._vectors: dict[int, object] = {}
        """Per vector length k, an iterator over k-sample lists cut from one block draw."""

    def __call__(self) -> float:
        """The next N(0, 1) sample."""
        try:
            return next(self._ones)
        except StopIteration:
            self._ones = iter(self.rng.standard_normal(self.block).tolist())
            return next(self._ones)

    def vector(self, k: int) -> list[float]:
        """k N(0, 1) samples at once, from a block of (block // k, k) draws of their own."""
        try:
            return next(self._vectors[k])
        except (KeyError, StopIteration):
            self._vectors[k] = it = iter(self.rng.standard_normal((self.block // k, k)).tolist())
            return next(it)

    def three(self) -> list[float]:
        """Three N(0, 1) samples at once (one call per IMU vector)."""
        return self.vector(3)

    def nine(self) -> list[float]:
        """Nine N(0, 1) samples at once (one call per IMU read: attitude, gyro and accelerometer)."""
        return self.vector(9)


@dataclass
class GpsReading:
    """One GPS solution (what GPS_RAW_INT carries), plus its local NED equivalent."""

    time_s: float
    fix_type: int
    satellites: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    north: float
    east: float
    down: float
    vn: float
    ve: float
    vd: float
    eph_m: float
    epv_m: float

    @property
    def groundspeed(self) -> float:
        """Horizontal speed, m/s."""
        return math.hypot(self.vn, self.ve)

    @property
    def cog_deg(self) -> float:
        """Course over ground, degrees in [0, 360)."""
        return math.degrees(math.atan2(self.ve, self.vn)) % 360.0

    @property
    def has_3d_fix(self) -> bool:
        """True for a 3D fix or better."""
        return self.fix_type >= GPS_FIX_3D


class Gps:
    """A GPS receiver: a noisy position/velocity solution at `gps_rate_hz` once it has a fix."""

    def __init__(self, config: SensorConfig, noise: NormalStream) -> None:
        self.config = config
        self.noise = noise
        self.last: GpsReading | None = None
        self._next_t = 0.0

    def due(self, t: float) -> bool:
        """True when a new solution is due at simulation time t."""
        return t + 1e-9 >= self._next_t

    def sample(self, t: float, true_ned: tuple[float, float, float], true_vel: tuple[float, float, float],
               to_lla) -> GpsReading:
        """Produce the solution at time t from the true position/velocity (`to_lla` maps NED to lat/lon/alt)."""
        c = self.config
        self._next_t = t + 1.0 / c.gps_rate_hz
        g = self.noise
        sats = 0 if c.gps_disabled else int(c.gps_satellites)
        fix = GPS_FIX_3D if (t >= c.gps_fix_delay_s and sats >= MIN_SATS_3D) else GPS_FIX_NONE
        if fix < GPS_FIX_3D:
            self.last = GpsReading(t, fix, sats, 0.0, 0.0, 0.0, math.nan, math.nan, math.nan,
                                   0.0, 0.0, 0.0, 99.99, 99.99)
            return self.last
        w = g.nine()  # one block draw per solution; its first six are used
        sh, sv = c.gps_noise_m, c.gps_vel_noise_mps
        n = true_ned[0] + sh * w[0]
        e = true_ned[1] + sh * w[1]
        d = true_ned[2] + c.gps_alt_noise_m * w[2]
        lat, lon, alt = to_lla(n, e, d)
        self.last = GpsReading(
            t, fix, sats, lat, lon, alt, n, e, d,
            true_vel[0] + sv * w[3], true_vel[1] + sv * w[4], true_vel[2] + sv * w[5],
            max(sh, 0.01), max(c.gps_alt_noise_m, 0.01),
        )
        return self.last


class Barometer:
    """Barometric altitude (and the ISA pressure/temperature it implies) with noise."""

    def __init__(self, config: SensorConfig, noise: NormalStream) -> None:
        self.config = config
        self.noise = noise

    def altitude(self, true_alt_msl: float) -> float:
        """Measured altitude above MSL, metres."""
        return true_alt_msl + self.config.baro_noise_m * self.noise()

    @staticmethod
    def pressure_pa(alt_msl: float) -> float:
        """ISA static pressure at an altitude (for SCALED_PRESSURE)."""
        return 101325.0 * (1.0 - 2.25577e-5 * alt_msl) ** 5.25588

    @staticmethod
    def temperature_c(alt_msl: float) -> float:
        """ISA temperature at an altitude."""
        return 15.0 - 0.0065 * alt_msl


class Imu:
    """Accelerometer (specific force, body axes), gyro, and the AHRS attitude, each with noise."""

    def __init__(self, config: SensorConfig, noise: NormalStream) -> None:
        self.config = config
        self.noise = noise

    def accel(self, f: tuple[float, float, float]) -> tuple[float, float, float]:
        """Measured specific force, m/s/s."""
        s = self.config.accel_noise_mps2
        a, b, c = self.noise.three()
        return f[0] + s * a, f[1] + s * b, f[2] + s * c

    def gyro(self, w: tuple[float, float, float]) -> tuple[float, float, float]:
        """Measured body rates, rad/s."""
        s = self.config.gyro_noise_rps
        a, b, c = self.noise.three()
        return w[0] + s * a, w[1] + s * b, w[2] + s * c

    def attitude(self, att: tuple[float, float, float]) -> tuple[float, float, float]:
        """AHRS roll, pitch, yaw, rad."""
        s = self.config.attitude_noise_rad
        a, b, c = self.noise.three()
        return att[0] + s * a, att[1] + s * b, att[2] + s * c

    def read(self, roll: float, pitch: float, yaw: float, p: float, q: float, r: float,
             fx: float, fy: float, fz: float) -> tuple[Vec3, Vec3, Vec3]:
        """(attitude, gyro, accel) from the true attitude, body rates and specific force, with one noise draw.

        The vehicle reads all three every control step: one 9-sample draw instead of three 3-sample ones.
        """
        c = self.config
        sa, sg, sf = c.attitude_noise_rad, c.gyro_noise_rps, c.accel_noise_mps2
        n0, n1, n2, n3, n4, n5, n6, n7, n8 = self.noise.nine()
        return ((roll + sa * n0, pitch + sa * n1, yaw + sa * n2), (p + sg * n3, q + sg * n4, r + sg * n5),
                (fx + sf * n6, fy + sf * n7, fz + sf * n8))


class RangeSensor:
    """Horizontal range from the drone to the current mailbox of a MailboxWorld, with noise."""

    def __init__(self, world: MailboxWorld, config: SensorConfig, noise: NormalStream) -> None:
        self.world = world
        self.config = config
        self.noise = noise

    def measure(self, north: float, east: float) -> float:
        """Measured range in metres from the true position, clipped to [0, the square's diagonal]."""
        return self.from_true(self.world.range_to(north, east))

    def from_true(self, r: float) -> float:
        """Measured range from the true range r (m), clipped to [0, the square's diagonal]."""
        s = self.config.range_noise_m
        if s > 0.0:
            r += s * self.noise()
        return min(max(r, 0.0), self.world.config.max_range)


class SensorSuite:
    """All sensors of the vehicle sharing one seeded random stream."""

    def __init__(self, config: SensorConfig, world: MailboxWorld) -> None:
        self.config = config
        self.noise = NormalStream(np.random.default_rng(config.seed))
        self.gps = Gps(config, self.noise)
        self.baro = Barometer(config, self.noise)
        self.imu = Imu(config, self.noise)
        self.range = RangeSensor(world, config, self.noise)
