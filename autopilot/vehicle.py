"""The vehicle: JSBSim F450 + sensors + estimator + controller + modes + fence + failsafe + mission.

This is the Python API the MAVLink endpoint (autopilot/mavlink/, autopilot/runner.py) drives.
It knows nothing of MAVLink bytes; numbers that MAVLink defines (custom modes, MAV_RESULT,
MAV_LANDED_STATE, MAV_SEVERITY, sensor bits, MAV_FRAME, MAV_CMD) are used as plain ints.

Construction
    v = Vehicle(VehicleConfig(...), wall_clock=time.monotonic)
    VehicleConfig: home_lat/home_lon/home_alt (home = the square's SOUTH-WEST corner = local
    origin; home_alt is the ground's MSL altitude), world (flightsim.world.WorldConfig),
    mailbox_seed, sensors (flightsim.sensors.SensorConfig), wind (flightsim.wind.WindConfig),
    param_file (MAVProxy `param save` format, applied after the defaults), control_rate_hz.
    Boots disarmed, on the ground at home, heading north, in STABILIZE (0). GPS gets a 3D fix
    after SensorConfig.gps_fix_delay_s (1 s) and the estimator settles ~1 s later: arm() is
    refused before that with "PreArm: ..." reasons.

Clock (simulation time; the runner paces it for --speedup)
    v.time_s            simulation seconds since boot (float); v.time_boot_ms (int); v.time_us (int)
    v.step()            one physics tick (1/240 s); estimator/controller run every 4th tick (60 Hz)
    v.run_for(seconds)  many ticks (fast path, use it for batches)
    v.dt                physics tick length (1/240)

Telemetry (from the ESTIMATE, as ArduPilot reports its EKF, unless named true_*)
    v.position_ned -> (n, e, d) m          v.velocity_ned -> (vn, ve, vd) m/s
    v.attitude -> (roll, pitch, yaw) rad   v.body_rates -> (p, q, r) rad/s (gyro)
    v.global_position -> (lat_deg, lon_deg, alt_msl_m, alt_rel_m)
    v.heading_deg (0..360)  v.groundspeed  v.airspeed  v.climb_rate (m/s, up +)  v.throttle_pct (0..100)
    v.gps -> flightsim.sensors.GpsReading (fix_type, satellites, lat_deg, lon_deg, alt_msl_m, eph_m,
             epv_m, vn/ve/vd, groundspeed, cog_deg, time_s) or None before the first sample
    v.battery -> Battery (voltage_v, current_a, remaining_pct, consumed_mah)
    v.sensor_bits -> (present, enabled, health) MAV_SYS_STATUS_SENSOR bitmasks for SYS_STATUS
    v.baro -> (pressure_hpa, temperature_c)
    v.home -> Home (lat_deg, lon_deg, alt_msl_m; local origin (0, 0, 0))
    v.range_m (measured mailbox range, m), v.range_max_m (square diagonal), v.finds (count, int)
    v.mode (custom_mode int), v.mode_name, v.armed, v.landed, v.landed_state (MAV_LANDED_STATE)
    v.position_target -> (n, e, d, yaw_rad) the active setpoint in GUIDED, else None
    v.mission_seq (current item), v.mission_count (items incl. home)
    v.true_position_ned(), v.true_velocity_ned()  (truth, for tests/bench only)

Commands: each returns CommandResult(ok, reason, result) with result a Result (MAV_RESULT).
A refusal's reason is ALREADY emitted through on_statustext (WARNING; PreArm texts CRITICAL) by the vehicle:
the endpoint only maps `result` into COMMAND_ACK and must not send the reason again.
    arm(force=False)            pre-arm checks: "PreArm: GPS 3D fix required", "PreArm: EKF not
                                settled", "PreArm: Vehicle outside fence"; mode: "Arm: Mode not armable"
    disarm(force=False)         refused in flight unless force
    set_mode(custom_mode)       ArduCopter numbers: STABILIZE 0, AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17
    takeoff(alt_m)              GUIDED, armed, on the ground
    land(), rtl()               = set_mode(9), set_mode(6)
    start_mission(first=None)   MISSION_START: switches to AUTO (from item `first`, default current/1)
    set_position_target_local(n, e, d, yaw=None)    absolute LOCAL_NED; GUIDED only (outside GUIDED
                                it is ignored silently like ArduCopter: ok False, result Result.IGNORED);
                                outside the fence: refused, "Fence: ..." WARNING, previous target kept
    local_target_from_frame(frame, x, y, z, yaw=None) -> (n, e, d, yaw)   MAV_FRAME 1/7/8/9 -> LOCAL_NED
                                (ArduCopter semantics: 7 offsets from the current position, 8/9
                                rotate by heading and offset; yaw relative for 8/9)
    set_position_target_global(lat, lon, alt, yaw=None, relative_alt=True)
    reposition(lat, lon, alt_rel, yaw=None, change_mode=True)   DO_REPOSITION (-> GUIDED)
    set_mission(items: list[autopilot.mission.MissionItem]) (item 0 = home, not flown; floats in
                                degrees for global frames), mission_items() (item 0 = current home),
    clear_mission(), set_mission_current(seq)
    gcs_heartbeat(wall_time_s=None)  record a GCS heartbeat (WALL clock; default wall_clock())
    reset_world(seed=None)      new search episode: new mailbox away from the drone, finds = 0

Events (subscribe with .connect(fn); called synchronously inside step()/commands)
    v.on_statustext(severity:int, text:str)  MAV_SEVERITY; mode changes, arming, "Reached command #3",
                                             "Mission complete", fence, failsafe, "Land complete", refusals
    v.on_mission_item_reached(seq:int)
    v.on_mission_current(seq:int)
    v.on_find(count:int)                     a mailbox was found (count after the find)

Parameters
    v.params: autopilot.params.ParamTable — names() in index order, index(name), name_at(i),
    get/set (ValueError with a reason), spec(name).mav_type, load_file(path). Changes apply live.

Also useful: v.prearm_failures() (list of "PreArm: ..." strings), v.failsafe.active (GCS
failsafe in force), v.statustext_log (recent (time_s, severity, text)), v.world (the
MailboxWorld: mailbox, found_count), v.geo (GeoOrigin: to_ned/to_lla around home),
modes.MODE_NAMES {custom_mode: name}.

Behaviour notes (ArduCopter-like unless said)
    - A fence breach (outside the box or above FENCE_ALT_MAX by more than FENCE_MARGIN) with
      FENCE_ACTION 4 switches to BRAKE, flies back to the nearest point 0.5 m inside, then
      resumes the previous mode (GUIDED holds that point). Ours: ArduCopter stays in BRAKE.
    - The GCS failsafe (FS_GCS_ENABLE 7, default) brakes, holds FS_GCS_HOLD simulated seconds,
      then lands; it watches only a GCS seen at least once, on the WALL clock.
    - Mission item 0 is home and never flown; AUTO starts at 1; "Reached command #N" per item.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Callable, NamedTuple

from autopilot import mission as msn
from autopilot.control import Controller, Gains, Setpoint
from autopilot.estimator import Estimator, EstimatorConfig
from autopilot.failsafe import ACTION_BRAKE_LAND, ACTION_LAND, ACTION_RTL, FailsafeConfig, GcsFailsafe
from autopilot.fence import Fence, FenceConfig
from autopilot.modes import AUTO, BRAKE, GUIDED, LAND, LOITER, MODE_CLASSES, RTL, STABILIZE, Mode
from autopilot.params import ParamTable, default_specs
from flightsim.f450 import REST_HEIGHT_M as _REST
from flightsim.f450 import F450, F450Config
from flightsim.geo import GeoOrigin
from flightsim.sensors import Barometer, GpsReading, SensorConfig, SensorSuite
from flightsim.wind import Wind, WindConfig
from flightsim.world import MailboxWorld, WorldConfig

SLOW_RATE_HZ = 10.0
"""Rate of the range sensor, find detection, fence-breach and failsafe checks (simulated)."""
# MAV_SEVERITY
SEV_CRITICAL, SEV_ERROR, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 3, 4, 5, 6
# MAV_LANDED_STATE
LANDED_UNDEFINED, LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 0, 1, 2, 3, 4
# MAV_SYS_STATUS_SENSOR bits
SENSOR_GYRO, SENSOR_ACCEL, SENSOR_MAG, SENSOR_BARO, SENSOR_GPS = 1, 2, 4, 8, 32
SENSOR_LASER = 256  # the mailbox range sensor reports as a distance sensor
SENSOR_RATE_CTRL, SENSOR_ATT_CTRL, SENSOR_YAW_CTRL, SENSOR_Z_CTRL, SENSOR_XY_CTRL = 1024, 2048, 4096, 8192, 16384
SENSOR_MOTORS, SENSOR_GEOFENCE, SENSOR_AHRS, SENSOR_BATTERY, SENSOR_PREARM = 32768, 1 << 20, 1 << 21, 1 << 25, 1 << 28
# MAV_FRAME for position targets
FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9


class Result(IntEnum):
    """MAV_RESULT values (IGNORED is ours: a silently ignored input, e.g. a target outside GUIDED)."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    IGNORED = 100


class CommandResult(NamedTuple):
    """Outcome of a command: ok, a short human reason (already sent as STATUSTEXT if refused), the MAV_RESULT."""

    ok: bool
    reason: str
    result: Result


class Hook:
    """A tiny event: connect(fn), disconnect(fn), and call it to emit."""

    def __init__(self) -> None:
        self._fns: list[Callable] = []

    def connect(self, fn: Callable) -> Callable:
        """Subscribe fn; returns it (usable as a decorator)."""
        self._fns.append(fn)
        return fn

    def disconnect(self, fn: Callable) -> None:
        """Unsubscribe fn."""
        if fn in self._fns:
            self._fns.remove(fn)

    def __call__(self, *args) -> None:
        for fn in list(self._fns):
            fn(*args)


@dataclass
class Home:
    """The home position: the local origin (the square's south-west corner)."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float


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
        return 13.2 + 3.6 * self.remaining_pct / 100.0 - 0.01 * self.current_a

    def update(self, throttle: float, armed: bool, dt: float) -> None:
        """Integrate the consumption over dt seconds."""
        self.current_a = (0.4 + 60.0 * throttle * throttle) if armed else 0.4
        self.consumed_mah += self.current_a * dt / 3.6


@dataclass
class VehicleConfig:
    """Everything that defines one simulated vehicle (defaults: a plain ArduPilot-SITL-like field)."""

    home_lat: float = 47.397742
    home_lon: float = 8.545594
    home_alt: float = 488.0
    """Ground altitude MSL at home, metres."""
    world: WorldConfig = field(default_factory=WorldConfig)
    mailbox_seed: int | None = 0
    sensors: SensorConfig = field(default_factory=SensorConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    param_file: str | None = None
    control_rate_hz: float = 60.0
    physics_rate_hz: float = 240.0


class Vehicle:
    """One simulated ArduCopter-like vehicle (see the module docstring for the API)."""

    def __init__(self, config: VehicleConfig | None = None,
                 wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.config = c = config or VehicleConfig()
        self.wall_clock = wall_clock
        # events
        self.on_statustext = Hook()
        self.on_mission_item_reached = Hook()
        self.on_mission_current = Hook()
        self.on_find = Hook()
        self.statustext_log: list[tuple[float, int, str]] = []
        # parts
        self.geo = GeoOrigin(c.home_lat, c.home_lon, c.home_alt)
        self.home = Home(c.home_lat, c.home_lon, c.home_alt)
        self.home_alt_msl = c.home_alt
        self.model = F450(F450Config(c.home_lat, c.home_lon, c.home_alt, 0.0, c.physics_rate_hz))
        self.dt = self.model.dt
        self._ctrl_div = max(1, int(round(c.physics_rate_hz / c.control_rate_hz)))
        self.ctrl_dt = self._ctrl_div * self.dt
        self.world = MailboxWorld(c.world, seed=c.mailbox_seed)
        self.sensors = SensorSuite(c.sensors, self.world)
        self.wind = Wind(c.wind)
        self.estimator = Estimator(EstimatorConfig(), self.ctrl_dt)
        self.controller = Controller(Gains())
        self.fence = Fence()
        self.failsafe = GcsFailsafe(FailsafeConfig(), clock=wall_clock)
        self.mission = msn.Mission()
        self.battery = Battery()
        self.params = ParamTable(default_specs(c.world.size))
        self._seed_params_from_config()
        if c.param_file:
            self.params.load_file(c.param_file)
        self.params.subscribe(self._param_changed)
        self._apply_params()
        # state
        self._tick = 0
        self.armed = False
        self.landed = True
        self.sp = Setpoint(motors_off=True)
        self.est_pos = [0.0, 0.0, 0.0]
        self.est_vel = [0.0, 0.0, 0.0]
        self.est_att = (0.0, 0.0, 0.0)
        self.gyro = (0.0, 0.0, 0.0)
        self.baro_alt = c.home_alt
        self.range_m = self.world.range_to(0.0, 0.0)
        self._found_inside = self.world.is_found(0.0, 0.0)
        self._idle_s = 0.0
        self._slow_div = max(1, int(round(c.control_rate_hz / SLOW_RATE_HZ)))
        self._slow_count = 0
        self._sticks = (0.0, 0.0, 0.0, 0.0)
        self._prearm_reported: str | None = None
        self.pending_origin: str | None = None
        self.pending_resume: int | None = None
        self._breached = False
        self._mode: Mode = MODE_CLASSES[STABILIZE](self)
        self._mode.enter()
        self._guided_yaw = 0.0

    # ------------------------------------------------------------------ parameters
    def _seed_params_from_config(self) -> None:
        s, w, p = self.config.sensors, self.config.wind, self.params
        p.set_many({
            "SIM_GPS_NOISE": s.gps_noise_m, "SIM_GPS_VNOISE": s.gps_vel_noise_mps,
            "SIM_GPS_HZ": round(s.gps_rate_hz), "SIM_GPS_NUMSATS": s.gps_satellites,
            "SIM_BARO_RND": s.baro_noise_m, "SIM_ACC_RND": s.accel_noise_mps2, "SIM_GYR_RND": s.gyro_noise_rps,
            "SIM_RNG_NOISE": s.range_noise_m, "SIM_WIND_SPD": w.speed_mps, "SIM_WIND_DIR": w.from_deg % 360.0,
            "SIM_WIND_TURB": w.gust_sigma_mps,
        })

    def _param_changed(self, name: str, value: float) -> None:
        self._apply_params()

    def _apply_params(self) -> None:
        """Push the parameter table into the parts (called on every change: they take effect live)."""
        p = self.params.get
        g = self.controller.gains
        g.pos_xy_p, g.vel_xy_p, g.vel_xy_i = p("PSC_POSXY_P"), p("PSC_VELXY_P"), p("PSC_VELXY_I")
        g.pos_z_p, g.vel_z_p, g.vel_z_i = p("PSC_POSZ_P"), p("PSC_VELZ_P"), p("PSC_VELZ_I")
        g.ang_rp_p = 0.5 * (p("ATC_ANG_RLL_P") + p("ATC_ANG_PIT_P"))
        g.ang_yaw_p = p("ATC_ANG_YAW_P")
        g.hover_throttle = p("MOT_THST_HOVER")
        g.speed_xy = p("WPNAV_SPEED") / 100.0
        g.speed_up = p("WPNAV_SPEED_UP") / 100.0
        g.speed_dn = p("WPNAV_SPEED_DN") / 100.0
        g.accel_xy = p("WPNAV_ACCEL") / 100.0
        g.jerk_xy = p("PSC_JERK_XY")
        g.angle_max = math.radians(p("ANGLE_MAX") / 100.0)
        self.fence.config = FenceConfig.from_params(self.params)
        self.failsafe.config = FailsafeConfig(int(p("FS_GCS_ENABLE")), p("FS_GCS_TIMEOUT"), p("FS_GCS_HOLD"))
        self.estimator.configure(EstimatorConfig(p("EK3_POSNE_M_NSE"), p("EK3_VELNE_M_NSE"),
                                                 p("EK3_ALT_M_NSE"), p("EK3_ACC_P_NSE")))
        s = self.sensors.config
        s.gps_noise_m, s.gps_vel_noise_mps = p("SIM_GPS_NOISE"), p("SIM_GPS_VNOISE")
        s.gps_rate_hz, s.gps_satellites = p("SIM_GPS_HZ"), int(p("SIM_GPS_NUMSATS"))
        s.baro_noise_m, s.accel_noise_mps2, s.gyro_noise_rps = p("SIM_BARO_RND"), p("SIM_ACC_RND"), p("SIM_GYR_RND")
        s.range_noise_m = p("SIM_RNG_NOISE")
        w = self.wind.config
        w.speed_mps, w.from_deg, w.gust_sigma_mps = p("SIM_WIND_SPD"), p("SIM_WIND_DIR"), p("SIM_WIND_TURB")
        self.battery.capacity_mah = p("BATT_CAPACITY")

    # ------------------------------------------------------------------ clock
    @property
    def time_s(self) -> float:
        """Simulation seconds since boot."""
        return self._tick * self.dt

    @property
    def time_boot_ms(self) -> int:
        """Simulation milliseconds since boot (MAVLink time_boot_ms)."""
        return int(self._tick * self.dt * 1000.0)

    @property
    def time_us(self) -> int:
        """Simulation microseconds since boot (MAVLink time_usec)."""
        return int(self._tick * self.dt * 1e6)

    def step(self) -> None:
        """One physics tick; the estimator/controller run on every `control_rate_hz` boundary."""
        self.model.run()
        self._tick += 1
        if self._tick % self._ctrl_div == 0:
            self._control_step()

    def run_for(self, seconds: float) -> None:
        """Advance the simulation by `seconds` (rounded to whole ticks)."""
        run = self.model.run
        div = self._ctrl_div
        tick = self._tick
        end = tick + int(round(seconds / self.dt))
        # run whole control periods in a bare loop: the per-tick Python cost is just run()
        while tick < end:
            k = min(div - tick % div, end - tick)
            for _ in range(k):
                run()
            tick += k
            self._tick = tick
            if tick % div == 0:
                self._control_step()

    # ------------------------------------------------------------------ the control step
    def _control_step(self) -> None:
        t = self._tick * self.dt
        dt = self.ctrl_dt
        m = self.model
        sens = self.sensors
        # truth -> sensors
        att_true = m.attitude()
        imu = sens.imu
        self.est_att = att = imu.attitude(att_true)
        self.gyro = imu.gyro(m.body_rates())
        f = imu.accel(m.specific_force_body())
        est = self.estimator
        est.predict(est.accel_ned_from_imu(f, att[0], att[1], att[2]), dt)
        gps = sens.gps
        if gps.due(t):
            r = gps.sample(t, self.true_position_ned(), m.velocity_ned(), self.geo.to_lla)
            self.baro_alt = sens.baro.altitude(m.alt_msl_m() - _REST)
            if r.fix_type >= 3:
                est.update_gps(r.north, r.east, r.vn, r.ve, r.vd, self.home_alt_msl - self.baro_alt)
            else:
                est.update_baro(self.home_alt_msl - self.baro_alt)
        self._slow_count += 1
        if self._slow_count >= self._slow_div:
            self._slow_count = 0
            n, e, _ = self.true_position_ned()
            self._slow_step(t, n, e)
        self.est_pos = est.pos
        self.est_vel = est.vel
        # wind (gusts evolve at the control rate)
        wind = self.wind
        if wind.active:
            m.set_wind_ned(*wind.update(dt))
        # mode -> setpoint -> controller -> sticks
        self._mode.update(dt)
        self.sp.on_ground = self.landed
        self._sticks = sticks = self.controller.update(self.sp, self.est_pos, self.est_vel, att, dt)
        m.set_sticks(*sticks)
        self.battery.update(sticks[3], self.armed, dt)
        # takeoff detection: airborne once clearly above the ground with the motors driving
        if self.landed and self.armed and -self.est_pos[2] > 0.3 and not self.sp.idle:
            self.landed = False
        # auto-disarm when armed but idle on the ground (ArduCopter's DISARM_DELAY)
        if self.armed and self.landed and self.sp.idle:
            self._idle_s += dt
            if self._idle_s >= self.params["DISARM_DELAY"] > 0:
                self._do_disarm("Disarming: idle on the ground")
        else:
            self._idle_s = 0.0

    def _slow_step(self, t: float, n: float, e: float) -> None:
        """Work at SLOW_RATE_HZ (10 Hz): range/find, fence breach, GCS failsafe."""
        self.range_m = self.sensors.range.measure(n, e)
        inside = self.world.is_found(n, e)
        if inside and not self._found_inside:
            self.world.register_find()  # non-episodic task: the world respawns the mailbox here
            self.range_m = self.sensors.range.measure(n, e)
            inside = self.world.is_found(n, e)
            self.on_find(self.world.found_count)
        self._found_inside = inside
        if not self.armed and not self.landed and self.model.on_ground():
            self.landed = True  # disarmed in the air (forced): down once the gear carries it
        if self.armed and not self.landed:
            self._check_fence()
        ev = self.failsafe.check()
        if ev == "lost" and self.armed and not self.landed:
            self._gcs_failsafe()
        elif ev == "regained" and self.armed:
            self.statustext(SEV_INFO, "GCS Failsafe Cleared")

    # ------------------------------------------------------------------ setpoint helpers (used by modes)
    def set_setpoint(self, north: float, east: float, down: float, climb_rate: float | None = None,
                     speed_xy: float | None = None) -> None:
        """Fly to a local NED point (climb_rate overrides the vertical loop, m/s down +)."""
        sp = self.sp
        sp.north, sp.east, sp.down = north, east, down
        sp.climb_rate = climb_rate
        sp.speed_xy = speed_xy
        sp.yaw = self._guided_yaw
        sp.motors_off = not self.armed
        sp.idle = False

    def set_idle(self) -> None:
        """Motors at idle if armed (off if disarmed), no attitude commands."""
        sp = self.sp
        sp.motors_off = not self.armed
        sp.idle = True
        p = self.est_pos
        sp.north, sp.east, sp.down = p[0], p[1], p[2]

    def stopping_point(self) -> tuple[float, float, float]:
        """Where the vehicle comes to rest if it brakes now (along its reference path when flying)."""
        c = self.controller
        if c.active:
            return c.path.stopping_point(c.gains)
        p = self.est_pos
        return p[0], p[1], p[2]

    def touchdown(self) -> None:
        """Called by the landing behaviour: landed, disarm."""
        self.landed = True
        self.statustext(SEV_INFO, "Land complete")
        self._do_disarm("Disarming: landed")

    def statustext(self, severity: int, text: str) -> None:
        """Emit a STATUSTEXT event (and keep it in statustext_log)."""
        self.statustext_log.append((self.time_s, severity, text))
        if len(self.statustext_log) > 500:
            del self.statustext_log[:100]
        self.on_statustext(severity, text)

    def mission_current_changed(self, seq: int) -> None:
        """Called by AUTO when the current item changes."""
        self.on_mission_current(seq)

    def mission_item_reached(self, seq: int) -> None:
        """Called by AUTO when an item is reached."""
        self.statustext(SEV_INFO, f"Reached command #{seq}")
        self.on_mission_item_reached(seq)

    # ------------------------------------------------------------------ fence and failsafe
    def _check_fence(self) -> None:
        mode = self._mode
        if mode.number == BRAKE and getattr(mode, "origin", None) == "fence":
            return  # already recovering
        why = self.fence.breach(*self.est_pos)
        if why is None:
            self._breached = False
            return
        action = self.fence.config.action
        target = {4: BRAKE, 1: RTL, 2: LAND}.get(action)
        if self._breached and (target is None or mode.number == target):
            return  # announced once per breach; RTL/LAND already on their way
        self._breached = True
        self.statustext(SEV_CRITICAL, f"Fence breached: {why}")
        if target is None or mode.number == target or (mode.number in (LAND, RTL) and mode.landing):
            return
        if target == BRAKE:
            self.pending_origin, self.pending_resume = "fence", mode.number
        self._switch_mode(target, "fence breach")

    def fence_returned(self, resume_mode: int | None, where: tuple[float, float, float]) -> None:
        """Called by BRAKE after a fence breach once back inside: resume the previous mode."""
        self.statustext(SEV_INFO, "Fence: back inside")
        nxt = resume_mode if resume_mode in (GUIDED, AUTO, LOITER) else LOITER
        if not self._switch_mode(nxt, "back inside fence"):
            self._switch_mode(LOITER, "back inside fence")
        if self._mode.number == GUIDED:
            self._mode.set_target(*where)

    def _gcs_failsafe(self) -> None:
        action = self.failsafe.config.action
        if self._mode.number == LAND or (self._mode.number == RTL and action != ACTION_LAND):
            self.statustext(SEV_CRITICAL, f"GCS Failsafe: heartbeat lost, continuing {self._mode.name}")
            return
        if action == ACTION_RTL:
            self.statustext(SEV_CRITICAL, "GCS Failsafe: heartbeat lost, RTL")
            self._switch_mode(RTL, "GCS failsafe")
        elif action == ACTION_LAND:
            self.statustext(SEV_CRITICAL, "GCS Failsafe: heartbeat lost, LAND")
            self._switch_mode(LAND, "GCS failsafe")
        elif action == ACTION_BRAKE_LAND:
            self.statustext(SEV_CRITICAL, "GCS Failsafe: heartbeat lost, BRAKE then LAND")
            self.pending_origin, self.pending_resume = "failsafe", None
            self._switch_mode(BRAKE, "GCS failsafe")

    def failsafe_hold_done(self) -> None:
        """Called by BRAKE when the failsafe's hold time is over."""
        self._switch_mode(LAND, "GCS failsafe")

    def reset_world(self, seed: int | None = None) -> None:
        """New episode of the search: fresh mailbox(es) away from the drone, find count back to 0."""
        n, e, _ = self.true_position_ned()
        self.world.reset(seed)
        self.world.spawn_away_from(n, e)
        self._found_inside = self.world.is_found(n, e)
        self.range_m = self.sensors.range.measure(n, e)

    def gcs_heartbeat(self, wall_time_s: float | None = None) -> None:
        """Record a heartbeat from a ground station (wall-clock seconds; default now)."""
        self.failsafe.heartbeat(wall_time_s)

    # ------------------------------------------------------------------ modes
    def _switch_mode(self, number: int, why: str = "") -> bool:
        cls = MODE_CLASSES[number]
        new = cls(self)
        reason = new.enter()
        self.pending_origin = self.pending_resume = None
        if reason:
            self.statustext(SEV_WARNING, reason)
            return False
        self._mode.exit()
        self._mode = new
        self.statustext(SEV_INFO, f"Mode {cls.name}" + (f" ({why})" if why else ""))
        return True

    @property
    def mode(self) -> int:
        """ArduCopter custom_mode number of the current mode."""
        return self._mode.number

    @property
    def mode_name(self) -> str:
        """Name of the current mode (ArduCopter's)."""
        return self._mode.name

    def _refuse(self, reason: str, result: Result = Result.DENIED, severity: int = SEV_WARNING) -> CommandResult:
        self.statustext(severity, reason)
        return CommandResult(False, reason, result)

    def set_mode(self, custom_mode: int) -> CommandResult:
        """Change flight mode (ArduCopter numbering)."""
        number = _as_int(custom_mode)
        if number is None:
            return self._refuse(f"Mode change failed: {custom_mode!r} is not a mode number")
        if number not in MODE_CLASSES:
            return self._refuse(f"Mode change failed: mode {number} is not supported", Result.UNSUPPORTED)
        if number == self._mode.number:
            return CommandResult(True, "", Result.ACCEPTED)
        cls = MODE_CLASSES[number]
        # like ArduCopter, any mode may be chosen while disarmed: arming runs the position checks
        if cls.requires_position and self.armed and not self.estimator.has_position:
            return self._refuse(f"Mode change failed: {cls.name} requires position", Result.FAILED)
        self.pending_origin = self.pending_resume = None
        new = cls(self)
        reason = new.enter()
        if reason:
            return self._refuse(reason, Result.FAILED)
        self._mode.exit()
        self._mode = new
        self.statustext(SEV_INFO, f"Mode {cls.name}")
        return CommandResult(True, "", Result.ACCEPTED)

    # ------------------------------------------------------------------ arming
    def prearm_failures(self) -> list[str]:
        """Reasons arming would be refused right now (empty when ready)."""
        out = []
        g = self.sensors.gps.last
        if g is None or g.fix_type < 3:
            out.append("PreArm: GPS 3D fix required")
        if not self.estimator.settled:
            out.append("PreArm: EKF not settled")
        if self.estimator.has_position and self.fence.breach(*self.est_pos):
            out.append("PreArm: Vehicle outside fence")
        if self.battery.remaining_pct < 10.0:
            out.append("PreArm: Battery below 10%")
        return out

    def arm(self, force: bool = False) -> CommandResult:
        """Arm the motors after the pre-arm checks (force or ARMING_CHECK=0 skips them)."""
        if self.armed:
            return CommandResult(True, "Already armed", Result.ACCEPTED)
        if not self._mode.armable:
            return self._refuse("Arm: Mode not armable", Result.FAILED)
        if not force and self.params["ARMING_CHECK"]:
            fails = self.prearm_failures()
            if fails:
                for f in fails[1:]:
                    self.statustext(SEV_CRITICAL, f)
                return self._refuse(fails[0], Result.FAILED, SEV_CRITICAL)
        if self._mode.number == AUTO:
            first = self.mission.first_nav(max(self.mission.current, 1))
            if first is None or first.command != msn.NAV_TAKEOFF:
                return self._refuse("Arm: AUTO mission must start with a takeoff", Result.FAILED)
        self.armed = True
        self.landed = True
        self._idle_s = 0.0
        self.controller.reset()
        self.statustext(SEV_INFO, "Arming motors")
        if self._mode.number == AUTO:
            self._mode.restart(max(self.mission.current, 1))
        elif self._mode.number in (GUIDED, LOITER):
            self._mode.enter()
        return CommandResult(True, "", Result.ACCEPTED)

    def disarm(self, force: bool = False) -> CommandResult:
        """Disarm; refused in flight unless force (ArduCopter's emergency stop)."""
        if not self.armed:
            return CommandResult(True, "Already disarmed", Result.ACCEPTED)
        if not self.landed and not force:
            return self._refuse("Disarm: vehicle is flying (use LAND, or force)", Result.FAILED)
        self._do_disarm("Disarming motors")
        return CommandResult(True, "", Result.ACCEPTED)

    def _do_disarm(self, text: str) -> None:
        self.armed = False
        self.sp.motors_off = True
        self.sp.idle = True
        self.controller.reset()
        self.statustext(SEV_INFO, text)

    # ------------------------------------------------------------------ guided commands
    def takeoff(self, alt_m: float) -> CommandResult:
        """NAV_TAKEOFF in GUIDED: climb to alt_m above home."""
        if not _finite(alt_m):
            return self._refuse(f"Takeoff: altitude {alt_m!r} is not a number", Result.DENIED)
        alt = float(alt_m)
        if alt <= 0.0:
            return self._refuse(f"Takeoff: altitude {alt_m!r} must be a positive number of metres", Result.DENIED)
        if self._mode.number != GUIDED:
            return self._refuse("Takeoff: switch to GUIDED first", Result.FAILED)
        if not self.armed:
            return self._refuse("Takeoff: arm first", Result.FAILED)
        if not self.landed:
            return self._refuse("Takeoff: already flying", Result.FAILED)
        n, e, _ = self.est_pos
        why = self.fence.check_target(min(max(n, self.fence.config.n_min), self.fence.config.n_max),
                                      min(max(e, self.fence.config.e_min), self.fence.config.e_max), -alt)
        if why:
            return self._refuse(why, Result.DENIED)
        self._mode.start_takeoff(alt)
        self.statustext(SEV_INFO, f"Takeoff to {alt:.1f} m")
        return CommandResult(True, "", Result.ACCEPTED)

    def land(self) -> CommandResult:
        """NAV_LAND: switch to LAND."""
        return self.set_mode(LAND)

    def rtl(self) -> CommandResult:
        """NAV_RETURN_TO_LAUNCH: switch to RTL."""
        return self.set_mode(RTL)

    def set_position_target_local(self, north: float, east: float, down: float,
                                  yaw: float | None = None) -> CommandResult:
        """GUIDED position target in absolute LOCAL_NED (yaw in rad, None = keep heading)."""
        if not (_finite(north) and _finite(east) and _finite(down)):
            return self._refuse("Guided: target has NaN, infinite or non-numeric fields", Result.DENIED)
        n, e, d = float(north), float(east), float(down)
        if self._mode.number != GUIDED:
            return CommandResult(False, "Guided: not in GUIDED mode", Result.IGNORED)
        if not self.armed or (self.landed and not self._mode.taking_off):
            return self._refuse("Guided: take off first", Result.FAILED)
        why = self.fence.check_target(n, e, d)
        if why:
            return self._refuse(why, Result.DENIED)
        if _finite(yaw):
            self._guided_yaw = float(yaw)
        self._mode.set_target(n, e, d)
        return CommandResult(True, "", Result.ACCEPTED)

    def local_target_from_frame(self, frame: int, x: float, y: float, z: float,
                                yaw: float | None = None) -> tuple[float, float, float, float | None]:
        """Convert a SET_POSITION_TARGET_LOCAL_NED position to absolute LOCAL_NED (ArduCopter's rules)."""
        if frame == FRAME_LOCAL_NED:
            return x, y, z, yaw
        p = self.est_pos
        if frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
            psi = self.est_att[2]
            c, s = math.cos(psi), math.sin(psi)
            x, y = x * c - y * s, x * s + y * c
            if yaw is not None:
                yaw = psi + yaw
        elif frame != FRAME_LOCAL_OFFSET_NED:
            raise ValueError(f"frame {frame} is not a local frame (use 1, 7, 8 or 9)")
        return p[0] + x, p[1] + y, p[2] + z, yaw

    def set_position_target_global(self, lat: float, lon: float, alt: float, yaw: float | None = None,
                                   relative_alt: bool = True) -> CommandResult:
        """GUIDED target in lat/lon (deg) and altitude (relative to home, or MSL)."""
        if not all(_finite(v) for v in (lat, lon, alt)):
            return self._refuse("Guided: target has NaN or infinite fields", Result.DENIED)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            return self._refuse(f"Guided: lat/lon ({lat}, {lon}) out of range", Result.DENIED)
        n, e, _ = self.geo.to_ned(lat, lon, self.home_alt_msl)
        d = -alt if relative_alt else self.home_alt_msl - alt
        return self.set_position_target_local(n, e, d, yaw)

    def reposition(self, lat: float, lon: float, alt_rel: float, yaw: float | None = None,
                   change_mode: bool = True) -> CommandResult:
        """DO_REPOSITION: fly to a location in GUIDED (switching to GUIDED if allowed)."""
        if not self.armed or (self.landed and not self._mode.taking_off):
            return self._refuse("Reposition: take off first", Result.FAILED)
        if self._mode.number != GUIDED:
            if not change_mode:
                return self._refuse("Reposition: not in GUIDED mode", Result.FAILED)
            res = self.set_mode(GUIDED)
            if not res.ok:
                return res
        if not _finite(alt_rel):
            alt_rel = -self.est_pos[2]  # DO_REPOSITION: NaN altitude means "keep the current one"
        return self.set_position_target_global(lat, lon, alt_rel, yaw, True)

    # ------------------------------------------------------------------ mission
    def set_mission(self, items: list[msn.MissionItem]) -> CommandResult:
        """Store a mission (item 0 = home); refused with a reason if an item is invalid or outside the fence."""
        items = list(items)
        why = msn.validate_items(items)
        if why is None:
            for it in items[1:]:
                if it.is_nav and it.command != msn.NAV_RETURN_TO_LAUNCH and (it.x or it.y or it.frame == 1):
                    n, e, d = msn.item_target_ned(it, self.geo.to_ned, self.home_alt_msl, (0.0, 0.0, -1.0))
                    if it.command == msn.NAV_LAND:
                        d = -1.0
                    f = self.fence.check_target(n, e, d)
                    if f:
                        why = f"{f} (mission item {it.seq})"
                        break
        if why:
            return self._refuse(why, Result.DENIED)
        if self._mode.number == AUTO and self.armed and not self.landed:
            self.mission.set(items)
            self._switch_mode(LOITER, "mission replaced")
        else:
            self.mission.set(items)
        self.on_mission_current(self.mission.current)
        return CommandResult(True, "", Result.ACCEPTED)

    def mission_items(self) -> list[msn.MissionItem]:
        """The stored mission for download; item 0 is the current home."""
        items = [msn.MissionItem(**vars(it)) for it in self.mission.items]
        home = msn.MissionItem(0, msn.NAV_WAYPOINT, msn.FRAME_GLOBAL, x=self.home.lat_deg,
                               y=self.home.lon_deg, z=self.home.alt_msl_m)
        if items:
            items[0] = home
        return items

    def clear_mission(self) -> CommandResult:
        """Delete the mission (AUTO, if flying, falls back to LOITER)."""
        if self._mode.number == AUTO and self.armed and not self.landed:
            self._switch_mode(LOITER, "mission cleared")
        self.mission.clear()
        return CommandResult(True, "", Result.ACCEPTED)

    def set_mission_current(self, seq: int) -> CommandResult:
        """MISSION_SET_CURRENT: make `seq` the current item (jumps there in AUTO)."""
        n = _as_int(seq)
        if n is None or not 0 <= n < self.mission.count:
            return self._refuse(f"Mission: no item {seq}", Result.DENIED)
        seq = max(n, 1) if self.mission.count > 1 else 0
        self.mission.current = seq
        if self._mode.number == AUTO:
            self._mode.restart(seq)
        else:
            self.on_mission_current(seq)
        return CommandResult(True, "", Result.ACCEPTED)

    def start_mission(self, first: int | None = None) -> CommandResult:
        """MISSION_START: switch to AUTO and fly from `first` (default the current item)."""
        if not self.mission.has_nav_items():
            return self._refuse("Mission: no mission to start", Result.FAILED)
        f = _as_int(first)
        if f is not None and 1 <= f < self.mission.count:
            self.mission.current = f
        if self._mode.number == AUTO:
            self._mode.restart(self.mission.current)
            return CommandResult(True, "", Result.ACCEPTED)
        return self.set_mode(AUTO)

    @property
    def mission_seq(self) -> int:
        """Current mission item."""
        return self.mission.current

    @property
    def mission_count(self) -> int:
        """Number of mission items including home."""
        return self.mission.count

    # ------------------------------------------------------------------ telemetry
    @property
    def position_ned(self) -> tuple[float, float, float]:
        """Estimated local position NED, m."""
        p = self.est_pos
        return p[0], p[1], p[2]

    @property
    def velocity_ned(self) -> tuple[float, float, float]:
        """Estimated velocity NED, m/s."""
        v = self.est_vel
        return v[0], v[1], v[2]

    @property
    def attitude(self) -> tuple[float, float, float]:
        """AHRS roll, pitch, yaw (rad, yaw in [-pi, pi))."""
        r, p, y = self.est_att
        return r, p, (y + math.pi) % (2 * math.pi) - math.pi

    @property
    def body_rates(self) -> tuple[float, float, float]:
        """Gyro body rates p, q, r (rad/s)."""
        return self.gyro

    @property
    def global_position(self) -> tuple[float, float, float, float]:
        """(lat deg, lon deg, alt MSL m, alt above home m) of the estimate."""
        n, e, d = self.est_pos
        lat, lon, alt = self.geo.to_lla(n, e, d)
        return lat, lon, alt, -d

    @property
    def heading_deg(self) -> float:
        """Heading in degrees [0, 360)."""
        return math.degrees(self.est_att[2]) % 360.0

    @property
    def groundspeed(self) -> float:
        """Estimated horizontal speed, m/s."""
        return math.hypot(self.est_vel[0], self.est_vel[1])

    @property
    def airspeed(self) -> float:
        """Speed relative to the air (ground velocity minus wind), m/s."""
        wn, we = self.wind.steady_ned()
        wn += self.wind.gust_n
        we += self.wind.gust_e
        return math.hypot(self.est_vel[0] - wn, self.est_vel[1] - we)

    @property
    def climb_rate(self) -> float:
        """Estimated climb rate, m/s (up positive)."""
        return -self.est_vel[2]

    @property
    def throttle_pct(self) -> float:
        """Collective throttle, percent."""
        return 100.0 * self._sticks[3]

    @property
    def gps(self) -> GpsReading | None:
        """The latest GPS solution (None before the first sample)."""
        return self.sensors.gps.last

    @property
    def baro(self) -> tuple[float, float]:
        """(pressure hPa, temperature degC) of the barometer."""
        return Barometer.pressure_pa(self.baro_alt) / 100.0, Barometer.temperature_c(self.baro_alt)

    @property
    def sensor_bits(self) -> tuple[int, int, int]:
        """(present, enabled, health) MAV_SYS_STATUS_SENSOR bitmasks."""
        present = (SENSOR_GYRO | SENSOR_ACCEL | SENSOR_MAG | SENSOR_BARO | SENSOR_GPS | SENSOR_LASER
                   | SENSOR_RATE_CTRL | SENSOR_ATT_CTRL | SENSOR_YAW_CTRL | SENSOR_Z_CTRL | SENSOR_XY_CTRL
                   | SENSOR_MOTORS | SENSOR_AHRS | SENSOR_BATTERY | SENSOR_PREARM | SENSOR_GEOFENCE)
        enabled = present
        if not self.fence.config.enabled:
            enabled &= ~SENSOR_GEOFENCE
        health = present
        g = self.sensors.gps.last
        if g is None or g.fix_type < 3:
            health &= ~SENSOR_GPS
        if not self.estimator.settled:
            health &= ~SENSOR_AHRS
        if self.prearm_failures():
            health &= ~SENSOR_PREARM
        if self.estimator.has_position and self.fence.breach(*self.est_pos):
            health &= ~SENSOR_GEOFENCE
        return present, enabled, health

    @property
    def range_max_m(self) -> float:
        """The range sensor's maximum (the square's diagonal), m."""
        return self.world.config.max_range

    @property
    def finds(self) -> int:
        """Mailboxes found so far."""
        return self.world.found_count

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE."""
        if not self.armed or self.landed:
            if self.armed and self._mode.taking_off:
                return LANDED_TAKEOFF
            return LANDED_ON_GROUND
        if self._mode.landing:
            return LANDED_LANDING
        if self._mode.taking_off:
            return LANDED_TAKEOFF
        return LANDED_IN_AIR

    @property
    def position_target(self) -> tuple[float, float, float, float] | None:
        """The GUIDED setpoint (n, e, d, yaw rad), None outside GUIDED or when idle."""
        if self._mode.number != GUIDED or self.sp.idle or self.sp.motors_off:
            return None
        sp = self.sp
        return sp.north, sp.east, sp.down, sp.yaw

    def true_position_ned(self) -> tuple[float, float, float]:
        """True local position NED (0 down = resting on the ground at home)."""
        m = self.model
        lat, lon = m.lat_lon_rad()
        g = self.geo
        return ((lat - _rad(g.lat_deg)) * g.m_per_rad_lat, (lon - _rad(g.lon_deg)) * g.m_per_rad_lon,
                self.home_alt_msl - (m.alt_msl_m() - _REST))

    def true_velocity_ned(self) -> tuple[float, float, float]:
        """True velocity NED, m/s."""
        return self.model.velocity_ned()


def _as_int(x) -> int | None:
    """x as an int if it is an integral finite number, else None."""
    if isinstance(x, bool):
        return None
    if isinstance(x, int):
        return x
    if isinstance(x, float) and math.isfinite(x) and x == int(x):
        return int(x)
    return None


def _finite(x) -> bool:
    """True for a finite int/float (not bool, not None, not a string)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _rad(deg: float) -> float:
    return deg * (math.pi / 180.0)

