"""The vehicle: a simulated F450 flown by an ArduCopter-like autopilot, behind one facade.

This is the Python API the MAVLink endpoint (autopilot/mavlink/, autopilot/runner.py) drives.
It knows nothing of MAVLink bytes; numbers that MAVLink defines (custom modes, MAV_RESULT,
MAV_LANDED_STATE, MAV_SEVERITY, sensor bits, MAV_FRAME, MAV_CMD) are used as plain ints
(autopilot/mav_enums.py). `Vehicle` builds the parts and forwards to them, split by job as
ArduPilot splits Copter:

    sitl/           the simulated aircraft (F450, wind, sensors, world, battery, SIM_* params, truth,
                    find detection), reached only through hal.Aircraft
    flight_loop     the tick scheduler: sensors -> estimator -> mode -> controller
    mode_switch     the one mode switch;  modes/ the flight modes, given a modes.context.ModeContext
    arming          pre-arm checks, arm, disarm       safety   fence/failsafe reactions, auto-disarm
    guided_targets  takeoff and GUIDED targets        mission_control  mission commands, AUTO's reports
    telemetry       the telemetry getters             events   hooks and STATUSTEXT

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
    v.step()            one physics tick (1/240 s); estimator/controller run every 12th tick (20 Hz)
    v.run_for(seconds)  many ticks (fast path, use it for batches)
    v.dt                physics tick length (1/240)

Telemetry (from the ESTIMATE, as ArduPilot reports its EKF, unless named true_*)
    v.position_ned -> (n, e, d) m          v.velocity_ned -> (vn, ve, vd) m/s
    v.attitude -> (roll, pitch, yaw) rad   v.body_rates -> (p, q, r) rad/s (gyro)
    v.global_position -> (lat_deg, lon_deg, alt_msl_m, alt_rel_m)
    v.heading_deg (0..360)  v.groundspeed  v.airspeed  v.climb_rate (m/s, up +)  v.throttle_pct (0..100)
    v.gps -> flightsim.sensors.GpsReading (fix_type, satellites, lat_deg, lon_deg, alt_msl_m, eph_m,
             epv_m, vn/ve/vd, groundspeed, cog_deg, time_s) or None before the first sample
    v.battery -> Battery (voltage_v, current_a, remaining_pct, consumed_mah; the simulated 4S pack drained by
             JSBSim's motors, autopilot/sitl/battery.py)   v.battery_charge_state (MAV_BATTERY_CHARGE_STATE)
    v.sensor_bits -> (present, enabled, health) MAV_SYS_STATUS_SENSOR bitmasks for SYS_STATUS
    v.baro -> (pressure_hpa, temperature_c)
    v.home -> Home (lat_deg, lon_deg, alt_msl_m; local origin (0, 0, 0))
    v.range_m (measured mailbox range, m), v.range_max_m (square diagonal), v.finds (count, int)
    v.mode (custom_mode int), v.mode_name, v.armed, v.landed, v.landed_state (MAV_LANDED_STATE)
    v.position_target -> (n, e, d, yaw_rad) the active setpoint in GUIDED, else None
    v.mission_seq (current item), v.mission_count (items incl. home)
    v.true_position_ned(), v.true_velocity_ned(), v.true_inertial()  (truth, for tests/bench and SIM_STATE)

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
                                outside the fence: refused, "Fence: ..." WARNING, previous target kept;
                                lower than GUID_ALT_MIN: refused likewise ("Guided: altitude ...")
    local_target_from_frame(frame, x, y, z, yaw=None) -> (n, e, d, yaw)   MAV_FRAME 1/7/8/9 -> LOCAL_NED
                                (ArduCopter semantics: 7 offsets from the current position, 8/9
                                rotate by heading and offset; yaw relative for 8/9)
    set_position_target_global(lat, lon, alt, yaw=None, relative_alt=True)
    reposition(lat, lon, alt_rel, yaw=None, change_mode=True)   DO_REPOSITION (-> GUIDED)
    set_mission(items: list[autopilot.mission_items.MissionItem]) (item 0 = home, not flown; floats in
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
failsafe in force), v.in_failsafe (GCS, battery or EKF failsafe), v.takeoff_refusal() (the wind limit), v.statustext_log (recent (time_s, severity, text)), v.world (the
MailboxWorld: mailbox, found_count), v.geo (GeoOrigin: to_ned/to_lla around home), v.sim (the
simulated aircraft), modes.MODE_NAMES {custom_mode: name}. Behaviour notes: autopilot/safety/reactions.py
(fence, failsafe, auto-disarm) and autopilot/mission_commands.py (item 0 is home, never flown).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Concatenate, Generic, ParamSpec, TypeVar, cast, overload

from autopilot import mission_items as msn
from autopilot.safety.arming import Arming
from autopilot.safety.battery_failsafe import BatteryFailsafe, BatteryFailsafeConfig
from autopilot.control import Controller, Gains, Setpoint
from autopilot.estimator import Estimator, EstimatorConfig
from autopilot.events import Hook, StatusTexts
from autopilot.safety.gcs_failsafe import FailsafeConfig, GcsFailsafe
from autopilot.safety.fence import Fence, FenceConfig
from autopilot.flight_loop import SLOW_RATE_HZ, FlightLoop, control_ticks
from autopilot.guided_targets import GuidedTargets
from autopilot.mav_enums import (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED,
                                 LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF, LANDED_UNDEFINED,
                                 SEV_CRITICAL, SEV_ERROR, SEV_INFO, SEV_NOTICE, SEV_WARNING, CommandResult, Result)
from autopilot.mission_commands import MissionControl
from autopilot.modes.services import ModeServices
from autopilot.modes.switch import ModeSwitch
from autopilot.modes import LAND, RTL, STABILIZE
from autopilot.params import ParamTable, default_specs
from autopilot.safety.reactions import Safety
from autopilot.sitl import Battery, SensorConfig, SimAircraft, WindConfig, WorldConfig
from autopilot.state import FlightState, Home
from autopilot.telemetry import Telemetry
from autopilot.safety.wind_limit import WindMonitor

__all__ = ["Vehicle", "VehicleConfig", "CommandResult", "Result", "Home", "Battery", "Hook", "SLOW_RATE_HZ",
           "SEV_CRITICAL", "SEV_ERROR", "SEV_WARNING", "SEV_NOTICE", "SEV_INFO",
           "LANDED_UNDEFINED", "LANDED_ON_GROUND", "LANDED_IN_AIR", "LANDED_TAKEOFF", "LANDED_LANDING",
           "FRAME_LOCAL_NED", "FRAME_LOCAL_OFFSET_NED", "FRAME_BODY_NED", "FRAME_BODY_OFFSET_NED"]

P = ParamSpec("P")
R = TypeVar("R")
T = TypeVar("T")


def _forward(part: str, fn: Callable[Concatenate[Any, P], R]) -> Callable[Concatenate[Any, P], R]:
    """A Vehicle method answered by its part `part` (same signature and docstring as `fn`)."""
    name = fn.__name__

    @functools.wraps(fn)
    def method(self: Any, *args: P.args, **kwargs: P.kwargs) -> R:
        return getattr(getattr(self, part), name)(*args, **kwargs)
    return method


class _FromTelemetry(Generic[T]):
    """A read-only Vehicle attribute answered by the Vehicle's Telemetry (same getter and docstring)."""

    def __init__(self, prop: Callable[[Telemetry], T]) -> None:
        # a property read off its class (typed as its getter); `.fget` is the getter itself
        self.fget = cast(Callable[[Telemetry], T], cast(property, prop).fget)
        self.__doc__ = prop.__doc__

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> _FromTelemetry[T]: ...
    @overload
    def __get__(self, obj: Vehicle, owner: type | None = None) -> T: ...

    def __get__(self, obj: Vehicle | None, owner: type | None = None) -> T | _FromTelemetry[T]:
        return self if obj is None else self.fget(obj.telemetry)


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
    control_rate_hz: float = 20.0
    """Rate of the estimator's output predictor, the modes and the position/velocity/attitude loops (the
    F450's own rate loop runs at the physics rate inside JSBSim). 20 Hz: the whole vehicle at about 0.7 of the
    bare JSBSim loop (about 0.5 at 60 Hz), the 1 m move settling as fast as at 60 Hz and gusts held as
    tightly; takeoffs into 10 m/s wind lean about 2 degrees more (docs/vehicle-speed.md). Keep it a divisor of 240 and a multiple of
    10 (the 10 Hz checks and the 5 Hz GPS then run at exactly their rates), and of 20 to meet the same gusts
    as other rates (WIND_RATE_HZ)."""
    physics_rate_hz: float = 240.0
    start_ne: tuple[float, float] = (0.0, 0.0)
    """Where the drone stands at boot, metres north/east of home (home stays the local origin and RTL point)."""


class Vehicle:
    """One simulated ArduCopter-like vehicle (see the module docstring for the API)."""

    def __init__(self, config: VehicleConfig | None = None,
                 wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.config = c = config or VehicleConfig()
        self.wall_clock = wall_clock
        # events
        self.texts = StatusTexts(clock=lambda: self.time_s)
        self.on_statustext = self.texts.hook
        self.on_mission_item_reached = Hook()
        self.on_mission_current = Hook()
        self.on_find = Hook()
        self.statustext_log = self.texts.log
        # the simulated aircraft, and the handles tests and tools use
        self.sim = sim = SimAircraft(c.home_lat, c.home_lon, c.home_alt, c.world, c.mailbox_seed, c.sensors,
                                     c.wind, c.physics_rate_hz, self.on_find, c.start_ne)
        self.geo, self.world, self.sensors, self.battery = sim.geo, sim.world, sim.sensors, sim.battery
        self.home = Home(c.home_lat, c.home_lon, c.home_alt)
        self.home_alt_msl = c.home_alt
        # the autopilot's parts
        self.state = st = FlightState()
        ctrl_dt = control_ticks(c.physics_rate_hz, c.control_rate_hz) * sim.dt
        self.estimator = Estimator(EstimatorConfig(), ctrl_dt)
        self.controller = Controller(Gains(stick_rate_gain=sim.stick_rate_gain))  # the plant's constant
        self.fence = Fence()
        self.failsafe = GcsFailsafe(FailsafeConfig(), clock=wall_clock)
        self.battery_failsafe = BatteryFailsafe()
        self.wind = WindMonitor()
        self.mission = msn.Mission()
        self.params = ParamTable(default_specs(c.world.size))
        sim.seed_params(self.params)
        if c.param_file:
            self.params.load_file(c.param_file)
        self.params.subscribe(self._apply_params)
        self._apply_params()
        texts = self.texts
        self.modes = ModeSwitch(st, texts, lambda: self.estimator.position_ok)
        self.arming = Arming(st, self.params, sim, self.estimator, self.fence, self.mission, self.modes,
                             self.controller, texts, self.battery_failsafe, self.takeoff_refusal)
        self.safety = Safety(st, self.params, self.fence, self.failsafe, self.modes, self.arming, texts, sim,
                             self.estimator, self.battery_failsafe, self.wind, lambda: self.time_s)
        self.guided = GuidedTargets(st, self.modes, self.fence, sim.geo, c.home_alt, texts,
                                    self.takeoff_refusal, lambda: self.params["GUID_ALT_MIN"])
        self.missions = MissionControl(st, self.mission, self.modes, self.fence, sim.geo, self.home, texts,
                                       self.on_mission_current, self.on_mission_item_reached)
        self.loop = FlightLoop(sim, st, self.estimator, self.controller, self.modes, self.safety, c.home_alt,
                               c.physics_rate_hz, c.control_rate_hz)
        self.dt, self.ctrl_dt = self.loop.dt, self.loop.ctrl_dt
        self.step, self.run_for = self.loop.step, self.loop.run_for  # the runner calls these every control period
        self.modes.start(ModeServices(st, self.params, self.mission, self.fence, sim.geo, c.home_alt,
                                      self.controller, texts, self.safety, self.missions, self.takeoff_refusal),
                         STABILIZE)
        self.telemetry = Telemetry(st, sim, self.estimator, self.fence, self.arming, self.modes, self.mission)

    def takeoff_refusal(self, what: str = "Takeoff") -> str | None:
        """Why a takeoff must not start now (the mean wind above TKOFF_WIND_MAX), or None."""
        return self.wind.refusal(self.params["TKOFF_WIND_MAX"], what)

    def _apply_params(self, *_changed: object) -> None:
        """Push the parameter table into the parts (called on every change: they take effect live)."""
        p = self.params
        self.controller.gains.set_from_params(p)
        self.fence.config = FenceConfig.from_params(p)
        self.failsafe.config = FailsafeConfig.from_params(p)
        self.battery_failsafe.config = BatteryFailsafeConfig.from_params(p)
        self.estimator.configure(EstimatorConfig.from_params(p))
        self.sim.apply_params(p)

    # ------------------------------------------------------------------ clock
    @property
    def time_s(self) -> float:
        """Simulation seconds since boot."""
        return self.loop.tick * self.dt

    @property
    def time_boot_ms(self) -> int:
        """Simulation milliseconds since boot (MAVLink time_boot_ms): whole milliseconds of `time_us`."""
        return self.time_us // 1000

    @property
    def time_us(self) -> int:
        """Simulation microseconds since boot (MAVLink time_usec), to the nearest: the ticks' float product lies a
        rounding error either side of a whole count (1.85 s as 1.8499999...), and truncating it would read an instant
        on the control grid as the one before it (a grant to 1850 ms then ran one control period more)."""
        return int(round(self.loop.tick * self.dt * 1e6))

    step = _forward("loop", FlightLoop.step)
    run_for = _forward("loop", FlightLoop.run_for)

    # ------------------------------------------------------------------ commands
    prearm_failures = _forward("arming", Arming.prearm_failures)
    arm = _forward("arming", Arming.arm)
    disarm = _forward("arming", Arming.disarm)
    set_mode = _forward("modes", ModeSwitch.request)
    takeoff = _forward("guided", GuidedTargets.takeoff)
    set_position_target_local = _forward("guided", GuidedTargets.set_position_target_local)
    local_target_from_frame = _forward("guided", GuidedTargets.local_target_from_frame)
    set_position_target_global = _forward("guided", GuidedTargets.set_position_target_global)
    reposition = _forward("guided", GuidedTargets.reposition)
    set_mission = _forward("missions", MissionControl.set_mission)
    mission_items = _forward("missions", MissionControl.mission_items)
    clear_mission = _forward("missions", MissionControl.clear_mission)
    set_mission_current = _forward("missions", MissionControl.set_mission_current)
    start_mission = _forward("missions", MissionControl.start_mission)
    reset_world = _forward("sim", SimAircraft.reset_world)
    true_position_ned = _forward("sim", SimAircraft.true_position_ned)
    true_velocity_ned = _forward("sim", SimAircraft.true_velocity_ned)
    true_inertial = _forward("sim", SimAircraft.true_inertial)

    def land(self) -> CommandResult:
        """NAV_LAND: switch to LAND."""
        return self.modes.request(LAND)

    def rtl(self) -> CommandResult:
        """NAV_RETURN_TO_LAUNCH: switch to RTL."""
        return self.modes.request(RTL)

    @property
    def in_failsafe(self) -> bool:
        """True while a failsafe (GCS, battery, EKF) is in force."""
        return self.safety.in_failsafe

    def gcs_heartbeat(self, wall_time_s: float | None = None) -> None:
        """Record a heartbeat from a ground station (wall-clock seconds; default now)."""
        self.failsafe.heartbeat(wall_time_s)

    # ------------------------------------------------------------------ telemetry
    @property
    def sp(self) -> Setpoint:
        """The setpoint the modes give the controller (tests and the bench read the GUIDED target here)."""
        return self.state.sp

    position_ned = _FromTelemetry(Telemetry.position_ned)
    velocity_ned = _FromTelemetry(Telemetry.velocity_ned)
    attitude = _FromTelemetry(Telemetry.attitude)
    body_rates = _FromTelemetry(Telemetry.body_rates)
    global_position = _FromTelemetry(Telemetry.global_position)
    heading_deg = _FromTelemetry(Telemetry.heading_deg)
    groundspeed = _FromTelemetry(Telemetry.groundspeed)
    airspeed = _FromTelemetry(Telemetry.airspeed)
    climb_rate = _FromTelemetry(Telemetry.climb_rate)
    throttle_pct = _FromTelemetry(Telemetry.throttle_pct)
    gps = _FromTelemetry(Telemetry.gps)
    baro = _FromTelemetry(Telemetry.baro)
    sensor_bits = _FromTelemetry(Telemetry.sensor_bits)
    battery_charge_state = _FromTelemetry(Telemetry.battery_charge_state)
    range_m = _FromTelemetry(Telemetry.range_m)
    range_max_m = _FromTelemetry(Telemetry.range_max_m)
    finds = _FromTelemetry(Telemetry.finds)
    armed = _FromTelemetry(Telemetry.armed)
    landed = _FromTelemetry(Telemetry.landed)
    mode = _FromTelemetry(Telemetry.mode)
    mode_name = _FromTelemetry(Telemetry.mode_name)
    landed_state = _FromTelemetry(Telemetry.landed_state)
    position_target = _FromTelemetry(Telemetry.position_target)
    mission_seq = _FromTelemetry(Telemetry.mission_seq)
    mission_count = _FromTelemetry(Telemetry.mission_count)
