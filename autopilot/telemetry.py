"""The vehicle's telemetry, assembled from the estimate as ArduPilot reports its EKF (autopilot/mavlink/telemetry_messages.py
turns it into messages). Truth is not here: the simulated aircraft has it, for tests and tools."""

from __future__ import annotations

import math

from autopilot.safety.arming import Arming
from autopilot.safety.battery_failsafe import CRITICAL, LOW
from autopilot.estimator import EKF_PRED_POS_HORIZ_ABS, Estimator
from autopilot.safety.fence import Fence
from autopilot.hal import Aircraft, BatteryState, GpsSolution
from autopilot.mav_enums import (GPS_FIX_3D, LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF,
                                 SENSOR_ACCEL, SENSOR_AHRS, SENSOR_ATT_CTRL, SENSOR_BARO, SENSOR_BATTERY,
                                 SENSOR_GEOFENCE, SENSOR_GPS, SENSOR_GYRO, SENSOR_LASER, SENSOR_MAG, SENSOR_MOTORS,
                                 SENSOR_PREARM, SENSOR_RATE_CTRL, SENSOR_XY_CTRL, SENSOR_YAW_CTRL, SENSOR_Z_CTRL)
from autopilot.mission_items import Mission
from autopilot.modes.switch import ModeSwitch
from autopilot.modes import GUIDED
from autopilot.state import FlightState

SENSORS_PRESENT = (SENSOR_GYRO | SENSOR_ACCEL | SENSOR_MAG | SENSOR_BARO | SENSOR_GPS | SENSOR_LASER
                   | SENSOR_RATE_CTRL | SENSOR_ATT_CTRL | SENSOR_YAW_CTRL | SENSOR_Z_CTRL | SENSOR_XY_CTRL
                   | SENSOR_MOTORS | SENSOR_AHRS | SENSOR_BATTERY | SENSOR_PREARM | SENSOR_GEOFENCE)


class Telemetry:
    """Read-only views of the vehicle's state in the units MAVLink reports."""

    def __init__(self, state: FlightState, aircraft: Aircraft, estimator: Estimator, fence: Fence,
                 arming: Arming, modes: ModeSwitch, mission: Mission) -> None:
        self.state = state
        self.aircraft = aircraft
        self.geo = aircraft.geo
        self.estimator = estimator
        self.fence = fence
        self.arming = arming
        self.modes = modes
        self.mission = mission

    @property
    def position_ned(self) -> tuple[float, float, float]:
        """Estimated local position NED, m."""
        p = self.state.est_pos
        return p[0], p[1], p[2]

    @property
    def velocity_ned(self) -> tuple[float, float, float]:
        """Estimated velocity NED, m/s."""
        v = self.state.est_vel
        return v[0], v[1], v[2]

    @property
    def attitude(self) -> tuple[float, float, float]:
        """AHRS roll, pitch, yaw (rad, yaw in [-pi, pi))."""
        r, p, y = self.state.est_att
        return r, p, (y + math.pi) % (2 * math.pi) - math.pi

    @property
    def body_rates(self) -> tuple[float, float, float]:
        """Gyro body rates p, q, r (rad/s)."""
        return self.state.gyro

    @property
    def global_position(self) -> tuple[float, float, float, float]:
        """(lat deg, lon deg, alt MSL m, alt above home m) of the estimate."""
        n, e, d = self.state.est_pos
        lat, lon, alt = self.geo.to_lla(n, e, d)
        return lat, lon, alt, -d

    @property
    def heading_deg(self) -> float:
        """Heading in degrees [0, 360)."""
        return math.degrees(self.state.est_att[2]) % 360.0

    @property
    def groundspeed(self) -> float:
        """Estimated horizontal speed, m/s."""
        v = self.state.est_vel
        return math.hypot(v[0], v[1])

    @property
    def airspeed(self) -> float:
        """Speed relative to the air (ground velocity minus wind), m/s."""
        wn, we = self.aircraft.wind_ne()
        v = self.state.est_vel
        return math.hypot(v[0] - wn, v[1] - we)

    @property
    def climb_rate(self) -> float:
        """Estimated climb rate, m/s (up positive)."""
        return -self.state.est_vel[2]

    @property
    def throttle_pct(self) -> float:
        """Collective throttle, percent."""
        return 100.0 * self.state.sticks[3]

    @property
    def gps(self) -> GpsSolution | None:
        """The latest GPS solution (None before the first sample)."""
        return self.aircraft.gps

    @property
    def baro(self) -> tuple[float, float]:
        """(pressure hPa, temperature degC) of the barometer."""
        return self.aircraft.baro()

    @property
    def battery(self) -> BatteryState:
        """The battery monitor (voltage_v, current_a, remaining_pct, consumed_mah)."""
        return self.aircraft.battery

    @property
    def sensor_bits(self) -> tuple[int, int, int]:
        """(present, enabled, health) MAV_SYS_STATUS_SENSOR bitmasks."""
        present = SENSORS_PRESENT
        enabled = present
        if not self.fence.config.enabled:
            enabled &= ~SENSOR_GEOFENCE
        health = present
        g = self.aircraft.gps
        if g is None or g.fix_type < GPS_FIX_3D:
            health &= ~SENSOR_GPS
        if not self.estimator.settled:
            health &= ~SENSOR_AHRS
        if self.arming.prearm_failures():
            health &= ~SENSOR_PREARM
        if self.estimator.has_position and self.fence.breach(*self.state.est_pos):
            health &= ~SENSOR_GEOFENCE
        if self.arming.battery_failsafe.level:
            health &= ~SENSOR_BATTERY  # as ArduPilot: a battery in failsafe is reported unhealthy
        return present, enabled, health

    @property
    def battery_charge_state(self) -> int:
        """MAV_BATTERY_CHARGE_STATE: 1 ok, 2 low, 3 critical (the battery failsafe's level)."""
        level = self.arming.battery_failsafe.level
        return 3 if level >= CRITICAL else 2 if level >= LOW else 1

    @property
    def ekf_status(self) -> tuple[int, float, float, float]:
        """EKF_STATUS_REPORT's (flags, velocity, horizontal and vertical position ratios)."""
        est = self.estimator
        flags = est.status_flags()
        if not self.state.armed and self.arming.prearm_failures():
            # on the ground, clients (DroneKit's is_armable, ArduCopter's own position_ok()) read the
            # predicted absolute position as "ready to fly": it is set only when arming would pass
            flags &= ~EKF_PRED_POS_HORIZ_ABS
        vel, horiz, vert = est.variances()
        return flags, vel, horiz, vert

    @property
    def range_m(self) -> float:
        """The measured mailbox range, m."""
        return self.aircraft.range_m

    @property
    def range_max_m(self) -> float:
        """The range sensor's maximum (the square's diagonal), m."""
        return self.aircraft.range_max_m

    @property
    def finds(self) -> int:
        """Mailboxes found so far."""
        return self.aircraft.finds

    @property
    def armed(self) -> bool:
        """Motors armed."""
        return self.state.armed

    @property
    def landed(self) -> bool:
        """On the ground."""
        return self.state.landed

    @property
    def mode(self) -> int:
        """ArduCopter custom_mode number of the current mode."""
        return self.modes.current.number

    @property
    def mode_name(self) -> str:
        """Name of the current mode (ArduCopter's)."""
        return self.modes.current.name

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE."""
        st, mode = self.state, self.modes.current
        if not st.armed or st.landed:
            if st.armed and mode.taking_off:
                return LANDED_TAKEOFF
            return LANDED_ON_GROUND
        if mode.landing:
            return LANDED_LANDING
        if mode.taking_off:
            return LANDED_TAKEOFF
        return LANDED_IN_AIR

    @property
    def position_target(self) -> tuple[float, float, float, float] | None:
        """The GUIDED setpoint (n, e, d, yaw rad), None outside GUIDED or when idle."""
        sp = self.state.sp
        if self.modes.current.number != GUIDED or sp.idle or sp.motors_off:
            return None
        return sp.north, sp.east, sp.down, sp.yaw

    @property
    def mission_seq(self) -> int:
        """Current mission item."""
        return self.mission.current

    @property
    def mission_count(self) -> int:
        """Number of mission items including home."""
        return self.mission.count
