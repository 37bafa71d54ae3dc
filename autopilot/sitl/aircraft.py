"""The simulated aircraft: JSBSim's F450, wind, sensors, the mailbox world and the battery.

This is the autopilot's SITL side (ArduPilot keeps its physics in libraries/SITL): it owns the
truth, turns it into noisy sensor readings, applies the autopilot's stick outputs, counts the
mailbox finds and takes the SIM_* parameters. The autopilot reaches it only through
`autopilot.hal.Aircraft`, which `SimAircraft` implements.

All sensors draw from one seeded random stream, so the order of the reads below is part of the
simulation's determinism: IMU (attitude, gyro, accel) every control step, then GPS and
barometer when the GPS is due, then the range sensor at the slow rate.
"""

from __future__ import annotations

import math
from typing import Callable

from autopilot.params import ParamTable
from autopilot.sitl.battery import Battery
from flightsim.f450 import REST_HEIGHT_M, STICK_RATE_GAIN, F450, F450Config
from flightsim.geo import GeoOrigin
from flightsim.sensors import Barometer, GpsReading, SensorConfig, SensorSuite
from flightsim.wind import Wind, WindConfig
from flightsim.world import MailboxWorld, WorldConfig

Vec3 = tuple[float, float, float]
DEG = math.pi / 180.0
WIND_RATE_HZ = 20.0
"""How often the gusts move on (their correlation time is seconds)."""
BATTERY_RATE_HZ = 10.0
"""How often the pack is drawn from the motors' current (ArduPilot reads its battery monitor at 10 Hz)."""


class SimAircraft:
    """One simulated F450 resting at `start_ne` (metres from home, the local origin), heading north, motors off.

    Home stays the square's south-west corner (the local origin, and where RTL goes); the start
    is only where the airframe is put down on the ground.
    """

    def __init__(self, home_lat: float, home_lon: float, home_alt: float, world: WorldConfig,
                 mailbox_seed: int | None, sensors: SensorConfig, wind: WindConfig,
                 physics_rate_hz: float, on_find: Callable[[int], None],
                 start_ne: tuple[float, float] = (0.0, 0.0)) -> None:
        self.geo = GeoOrigin(home_lat, home_lon, home_alt)
        self.home_alt_msl = home_alt
        start_lat, start_lon, _ = self.geo.to_lla(start_ne[0], start_ne[1], 0.0)
        self.model = F450(F450Config(start_lat, start_lon, home_alt, 0.0, physics_rate_hz))
        self.dt = self.model.dt
        self.stick_rate_gain = STICK_RATE_GAIN
        self.world = MailboxWorld(world, seed=mailbox_seed)
        self.sensors = SensorSuite(sensors, self.world)
        self.wind = Wind(wind)
        self._wind_on = self.wind.active
        """Whether the wind needs updating (false in still air: then a control step skips it)."""
        self.battery = Battery()
        self._inertial, self._imu_read = self.model.inertial, self.sensors.imu.read  # bound once: every control step
        self.gps_due = self.sensors.gps.due  # the hal method below, without a call through it every control step
        node = self.model.fdm.get_property_manager().get_node
        # what the motors draw: each ESC takes throttle x motor current (see sitl/battery.py)
        self._motor_nodes = [(node(f"fcs/throttle-pos-norm[{i}]", False),
                              node(f"propulsion/engine[{i}]/current-amperes", False)) for i in range(4)]
        self._batt_applied: tuple[float, float] | None = None
        self._batt_dt = 0.0
        """Seconds of stick outputs since the pack was last drawn."""
        self._wind_dt = 0.0
        """Seconds since the gusts last moved on."""
        self.on_find = on_find
        self.baro_alt = home_alt
        self.range_m = self.world.range_to(*start_ne)
        self._found_inside = self.world.is_found(*start_ne)

    # ------------------------------------------------------------------ SIM_* parameters
    def seed_params(self, params: ParamTable) -> None:
        """Start the SIM_* parameters from the configuration the aircraft was built with."""
        s, w = self.sensors.config, self.wind.config
        params.set_many({
            "SIM_GPS_NOISE": s.gps_noise_m, "SIM_GPS_VNOISE": s.gps_vel_noise_mps,
            "SIM_GPS_HZ": round(s.gps_rate_hz), "SIM_GPS_NUMSATS": s.gps_satellites,
            "SIM_BARO_RND": s.baro_noise_m, "SIM_ACC_RND": s.accel_noise_mps2, "SIM_GYR_RND": s.gyro_noise_rps,
            "SIM_RNG_NOISE": s.range_noise_m, "SIM_WIND_SPD": w.speed_mps, "SIM_WIND_DIR": w.from_deg % 360.0,
            "SIM_WIND_TURB": w.gust_sigma_mps, "SIM_GPS_DISABLE": int(s.gps_disabled),
        })
        self._batt_applied = (params.get("SIM_BATT_VOLTAGE"), params.get("SIM_BATT_CAP_AH"))
        self.battery.restart(*self._batt_applied)

    def apply_params(self, params: ParamTable) -> None:
        """Take the SIM_* parameters (and the battery's capacity) live."""
        p = params.get
        s = self.sensors.config
        s.gps_noise_m, s.gps_vel_noise_mps = p("SIM_GPS_NOISE"), p("SIM_GPS_VNOISE")
        s.gps_rate_hz, s.gps_satellites = p("SIM_GPS_HZ"), int(p("SIM_GPS_NUMSATS"))
        s.baro_noise_m, s.accel_noise_mps2, s.gyro_noise_rps = p("SIM_BARO_RND"), p("SIM_ACC_RND"), p("SIM_GYR_RND")
        s.range_noise_m = p("SIM_RNG_NOISE")
        s.gps_disabled = bool(p("SIM_GPS_DISABLE"))
        w = self.wind.config
        w.speed_mps, w.from_deg, w.gust_sigma_mps = p("SIM_WIND_SPD"), p("SIM_WIND_DIR"), p("SIM_WIND_TURB")
        self._wind_on = self.wind.active
        b = self.battery
        b.capacity_mah, b.resistance_ohm = p("BATT_CAPACITY"), p("SIM_BATT_RES_OHM")
        batt = (p("SIM_BATT_VOLTAGE"), p("SIM_BATT_CAP_AH"))
        if batt != self._batt_applied:  # only a change re-initialises the pack (every set calls this)
            self._batt_applied = batt
            b.restart(*batt)

    # ------------------------------------------------------------------ autopilot.hal.Aircraft
    def run(self, ticks: int) -> None:
        """Advance the physics by `ticks` ticks."""
        run = self.model.run
        for _ in range(ticks):
            run()

    def read_imu(self) -> tuple[Vec3, Vec3, Vec3]:
        """(AHRS attitude rad, gyro rad/s, specific force m/s/s in body axes)."""
        return self._imu_read(*self._inertial())

    def gps_due(self, t: float) -> bool:
        """True when a GPS solution is due at simulation time t."""
        return self.sensors.gps.due(t)

    def sample_gps(self, t: float) -> tuple[GpsReading, float]:
        """The GPS solution and barometric altitude (MSL, m) at time t."""
        m = self.model
        sens = self.sensors
        r = sens.gps.sample(t, self.true_position_ned(), m.velocity_ned(), self.geo.to_lla)
        self.baro_alt = sens.baro.altitude(m.alt_msl_m() - REST_HEIGHT_M)
        return r, self.baro_alt

    @property
    def gps(self) -> GpsReading | None:
        """The latest GPS solution (None before the first)."""
        return self.sensors.gps.last

    def baro(self) -> tuple[float, float]:
        """(pressure hPa, temperature degC) of the latest barometer sample."""
        return Barometer.pressure_pa(self.baro_alt) / 100.0, Barometer.temperature_c(self.baro_alt)

    def sense_mailbox(self) -> None:
        """Measure the range to the mailbox; arriving over one counts a find (and may respawn it)."""
        n, e, _ = self.true_position_ned()
        world = self.world
        r = world.range_to(n, e)  # once for the sensor and the find (this runs at 10 Hz)
        self.range_m = self.sensors.range.from_true(r)
        inside = world.found_at(r)
        if inside and not self._found_inside:
            world.register_find()  # non-episodic task: the world respawns the mailbox here
            self.range_m = self.sensors.range.measure(n, e)
            inside = world.is_found(n, e)
            self.on_find(world.found_count)
        self._found_inside = inside

    def on_ground(self) -> bool:
        """True while the gear carries the aircraft."""
        return self.model.on_ground()

    def actuate(self, sticks: tuple[float, float, float, float], armed: bool, dt: float) -> None:
        """Apply (roll, pitch, yaw, throttle) stick outputs for the next dt seconds; the wind and battery run on with them."""
        model = self.model
        model.set_sticks(*sticks)
        if self._wind_on:
            # gusts evolve at WIND_RATE_HZ whatever the control rate, so that every control rate meets the same
            # gusts (a gust drawn per control step made each rate fly its own wind, and comparisons between
            # rates compared winds)
            self._wind_dt = due = self._wind_dt + dt
            if due >= 1.0 / WIND_RATE_HZ - 1e-9:
                self._wind_dt = 0.0
                wind = self.wind
                model.set_wind_ned(*wind.update(due))
                self._wind_on = wind.active
        # the current is read and integrated at BATTERY_RATE_HZ: the 8 property reads and the curve lookup are
        # the dearest part of a control step otherwise, and the pack changes far slower
        self._batt_dt = due = self._batt_dt + dt
        if due >= 1.0 / BATTERY_RATE_HZ - 1e-9:
            self._batt_dt = 0.0
            self.battery.update(sum(t.get_double_value() * a.get_double_value() for t, a in self._motor_nodes), due)

    def wind_ne(self) -> tuple[float, float]:
        """Air velocity north, east (m/s), steady wind plus gust."""
        if not self._wind_on:
            return 0.0, 0.0  # still air (the slow checks and the airspeed ask often)
        wind = self.wind
        wn, we = wind.steady_ned()
        wn += wind.gust_n
        we += wind.gust_e
        return wn, we

    @property
    def range_max_m(self) -> float:
        """The range sensor's maximum (the square's diagonal), m."""
        return self.world.config.max_range

    @property
    def finds(self) -> int:
        """Mailboxes found so far."""
        return self.world.found_count

    # ------------------------------------------------------------------ truth and the task (tests, tools)
    def true_position_ned(self) -> Vec3:
        """True local position NED (0 down = resting on the ground at home)."""
        m = self.model
        lat, lon = m.lat_lon_rad()
        g = self.geo
        return ((lat - g.lat_deg * DEG) * g.m_per_rad_lat, (lon - g.lon_deg * DEG) * g.m_per_rad_lon,
                self.home_alt_msl - (m.alt_msl_m() - REST_HEIGHT_M))

    def true_velocity_ned(self) -> Vec3:
        """True velocity NED, m/s."""
        return self.model.velocity_ned()

    def true_inertial(self) -> tuple[Vec3, Vec3, Vec3]:
        """True (attitude rad, body rates rad/s, specific force m/s/s body axes): what SIM_STATE reports."""
        m = self.model
        return m.attitude(), m.body_rates(), m.specific_force_body()

    def reset_world(self, seed: int | None = None) -> None:
        """New episode of the search: fresh mailbox(es) away from the drone, find count back to 0."""
        n, e, _ = self.true_position_ned()
        self.world.reset(seed)
        self.world.spawn_away_from(n, e)
        self._found_inside = self.world.is_found(n, e)
        self.range_m = self.sensors.range.measure(n, e)
