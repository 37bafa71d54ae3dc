"""Builds the vehicle's telemetry messages from the Vehicle's documented telemetry getters.

Every timestamp is simulation time (``time_boot_ms`` = simulated milliseconds since start,
``time_usec`` likewise; SYSTEM_TIME's Unix time is the wall-clock start plus simulated time).
Units and conventions are ArduCopter's, so MAVProxy, MAVSDK and QGroundControl display them
as they would a SITL: altitudes in mm (MSL and relative to home), speeds in cm/s, headings
in centidegrees, DISTANCE_SENSOR as docs/interfaces.md specifies.
"""

from __future__ import annotations

import math
import time

from autopilot.mavlink.dialect import mavlink as M

# the vehicle numbers its modes as ArduCopter's custom_mode does, and the dialect names those
STABILIZE, AUTO = M.COPTER_MODE_STABILIZE, M.COPTER_MODE_AUTO
FIRMWARE_VERSION = (4, 5, 7)
"""Reported in AUTOPILOT_VERSION as an ArduCopter release, so clients pick ArduPilot behaviour."""
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
"""No FTP bit: clients that look at it use the parameter protocol straight away."""

POSITION_MASK_TYPE = 0x0DF8  # position only, yaw used: what POSITION_TARGET_LOCAL_NED reports


def _i32(v: float) -> int:
    return max(-2**31, min(2**31 - 1, int(round(v)))) if math.isfinite(v) else 0


def _i16(v: float) -> int:
    return max(-32768, min(32767, int(round(v)))) if math.isfinite(v) else 0


def _u16(v: float, none: int = 65535) -> int:
    """Clamp to uint16; 65535 (MAVLink's "unknown") for NaN."""
    return max(0, min(65534, int(round(v)))) if math.isfinite(v) else none


class Telemetry:
    """One builder per streamable message; ``build(msg_id)`` returns a message or None."""

    def __init__(self, vehicle) -> None:
        self.v = vehicle
        self.unix_start = time.time()
        self._builders = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: self.mission_current,
            M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: self.position_target_local_ned,
            M.MAVLINK_MSG_ID_DISTANCE_SENSOR: self.distance_sensor,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: self.ekf_status_report,
            M.MAVLINK_MSG_ID_SIM_STATE: self.sim_state,
            M.MAVLINK_MSG_ID_SIMSTATE: self.simstate,
        }

    def can_build(self, msg_id: int) -> bool:
        """True for messages the vehicle can produce."""
        return msg_id in self._builders

    def build(self, msg_id: int):
        """The current value of message `msg_id` (None if not applicable now)."""
        builder = self._builders.get(msg_id)
        return None if builder is None else builder()

    # ------------------------------------------------------------ messages
    def heartbeat(self):
        """HEARTBEAT as ArduCopter sends it (custom mode = flight mode number)."""
        v = self.v
        base = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
                | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if v.mode != STABILIZE:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED  # every other mode runs the position controller
        if v.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        failsafe = v.in_failsafe
        status = M.MAV_STATE_CRITICAL if failsafe else M.MAV_STATE_ACTIVE if v.armed else M.MAV_STATE_STANDBY
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                           v.mode, status, 3)

    def sys_status(self):
        """SYS_STATUS with the vehicle's sensor bits (MAVSDK reads GPS and pre-arm health there)."""
        v = self.v
        present, enabled, health = v.sensor_bits
        b = v.battery
        return M.MAVLink_sys_status_message(
            present, enabled, health, 200, _u16(b.voltage_v * 1000.0), _i16(b.current_a * 100.0),
            int(max(0, min(100, b.remaining_pct))), 0, 0, 0, 0, 0, 0)

    def gps_raw_int(self):
        """GPS_RAW_INT from the (noisy) GPS receiver."""
        g = self.v.gps
        if g is None:
            return M.MAVLink_gps_raw_int_message(self.v.time_us, M.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 65535, 65535,
                                                 65535, 65535, 0)
        return M.MAVLink_gps_raw_int_message(
            self.v.time_us, g.fix_type, _i32(g.lat_deg * 1e7), _i32(g.lon_deg * 1e7), _i32(g.alt_msl_m * 1000.0),
            _u16(g.eph_m * 100.0), _u16(g.epv_m * 100.0), _u16(g.groundspeed * 100.0), _u16(g.cog_deg * 100.0),
            g.satellites)

    def global_position_int(self):
        """GLOBAL_POSITION_INT from the estimate (MSL and relative altitude, mm)."""
        v = self.v
        lat, lon, alt, rel = v.global_position
        vn, ve, vd = v.velocity_ned
        return M.MAVLink_global_position_int_message(
            v.time_boot_ms, _i32(lat * 1e7), _i32(lon * 1e7), _i32(alt * 1000.0), _i32(rel * 1000.0),
            _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0), _u16(v.heading_deg * 100.0) % 36000)

    def local_position_ned(self):
        """LOCAL_POSITION_NED from the estimate, origin at home."""
        v = self.v
        x, y, z = v.position_ned
        vx, vy, vz = v.velocity_ned
        return M.MAVLink_local_position_ned_message(v.time_boot_ms, x, y, z, vx, vy, vz)

    def attitude(self):
        """ATTITUDE (radians, rad/s)."""
        v = self.v
        r, p, y = v.attitude
        rr, pr, yr = v.body_rates
        return M.MAVLink_attitude_message(v.time_boot_ms, r, p, y, rr, pr, yr)

    def vfr_hud(self):
        """VFR_HUD (altitude MSL, as ArduPilot sends it)."""
        v = self.v
        return M.MAVLink_vfr_hud_message(v.airspeed, v.groundspeed, int(v.heading_deg) % 360,
                                         int(round(v.throttle_pct)), v.global_position[2], v.climb_rate)

    def home_position(self):
        """HOME_POSITION: home is the origin of the local frame."""
        h = self.v.home
        return M.MAVLink_home_position_message(_i32(h.lat_deg * 1e7), _i32(h.lon_deg * 1e7), _i32(h.alt_msl_m * 1000.0),
                                               0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, self.v.time_us)

    def extended_sys_state(self):
        """EXTENDED_SYS_STATE with the landed state (on ground / takeoff / in air / landing)."""
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, self.v.landed_state)

    def battery_status(self):
        """BATTERY_STATUS of the simulated pack; charge_state follows the battery failsafe (LOW, CRITICAL)."""
        b = self.v.battery
        cells = [_u16(b.voltage_v * 1000.0)] + [65535] * 9
        return M.MAVLink_battery_status_message(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767,
                                                cells, _i16(b.current_a * 100.0), int(b.consumed_mah), -1,
                                                int(max(0, min(100, b.remaining_pct))), 0,
                                                self.v.battery_charge_state)

    def system_time(self):
        """SYSTEM_TIME: Unix time = wall-clock start + simulated time, boot time = simulated."""
        v = self.v
        return M.MAVLink_system_time_message(int((self.unix_start + v.time_s) * 1e6), v.time_boot_ms)

    def mission_current(self):
        """MISSION_CURRENT: the AUTO pointer, the number of items (home excluded) and the state."""
        v = self.v
        count = v.mission_count
        seq = v.mission_seq
        if count <= 1:
            state = M.MISSION_STATE_NO_MISSION
        elif v.mode == AUTO:
            state = M.MISSION_STATE_ACTIVE
        else:
            state = M.MISSION_STATE_NOT_STARTED
        return M.MAVLink_mission_current_message(seq, max(count - 1, 0), state, 1 if v.mode == AUTO else 0)

    def position_target_local_ned(self):
        """POSITION_TARGET_LOCAL_NED: the GUIDED setpoint (only in GUIDED, as ArduCopter)."""
        v = self.v
        target = v.position_target
        if target is None:
            return None
        n, e, d, yaw = target
        return M.MAVLink_position_target_local_ned_message(
            v.time_boot_ms, M.MAV_FRAME_LOCAL_NED, POSITION_MASK_TYPE, n, e, d, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            yaw, 0.0)

    def distance_sensor(self):
        """DISTANCE_SENSOR: the mailbox range (encoding in docs/interfaces.md)."""
        v = self.v
        return M.MAVLink_distance_sensor_message(
            v.time_boot_ms, 0, _u16(v.range_max_m * 100.0), _u16(v.range_m * 100.0), M.MAV_DISTANCE_SENSOR_UNKNOWN,
            v.finds % 256, M.MAV_SENSOR_ROTATION_NONE, 255)

    def ekf_status_report(self):
        """EKF_STATUS_REPORT (ardupilotmega): the estimator's flags; DroneKit's ekf_ok and is_armable read them."""
        flags, vel, horiz, vert = self.v.telemetry.ekf_status
        return M.MAVLink_ekf_status_report_message(flags, vel, horiz, vert, 0.0, 0.0, 0.0)

    def sim_state(self):
        """SIM_STATE: the simulation's TRUTH (position, attitude, velocity), as ArduPilot's SITL sends it.

        Off by default; a test or bench asks for it with SET_MESSAGE_INTERVAL to measure where the
        vehicle really is (fence excursions, settle times), not where it thinks it is.
        """
        v = self.v
        (r, p, y), (gp, gq, gr), (ax, ay, az) = v.true_inertial()
        n, e, d = v.true_position_ned()
        lat, lon, alt = v.geo.to_lla(n, e, d)
        vn, ve, vd = v.true_velocity_ned()
        cr, sr, cp, sp, cy, sy = (math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2),
                                  math.cos(y / 2), math.sin(y / 2))
        q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
             cr * cp * sy - sr * sp * cy)
        return M.MAVLink_sim_state_message(*q, r, p, y, ax, ay, az, gp, gq, gr, lat, lon, alt, 0.0, 0.0, vn, ve, vd,
                                           _i32(lat * 1e7), _i32(lon * 1e7))

    def simstate(self):
        """SIMSTATE (ardupilotmega): the true attitude, accelerations, rates and position (degE7)."""
        v = self.v
        (r, p, y), (gp, gq, gr), (ax, ay, az) = v.true_inertial()
        lat, lon, _ = v.geo.to_lla(*v.true_position_ned())
        return M.MAVLink_simstate_message(r, p, y, ax, ay, az, gp, gq, gr, _i32(lat * 1e7), _i32(lon * 1e7))

    def autopilot_version(self):
        """AUTOPILOT_VERSION: capabilities and an ArduCopter-style version number."""
        major, minor, patch = FIRMWARE_VERSION
        version = (major << 24) | (minor << 16) | (patch << 8) | M.FIRMWARE_VERSION_TYPE_OFFICIAL
        return M.MAVLink_autopilot_version_message(CAPABILITIES, version, 0, 0, 0, list(b"xdrone\0\0"),
                                                   [0] * 8, [0] * 8, 0, 0, 0)
