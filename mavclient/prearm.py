"""Is the vehicle armable? Its own pre-arm health, read from telemetry before the arm command is sent.

A GCS script that arms at once is refused while the GPS has no 3D fix or the estimator has not
settled, and every refusal is a CRITICAL "PreArm: ..." text on every ground station. DroneKit's
`is_armable` and a MAVProxy user wait for the vehicle instead; so does the pilot:

- SYS_STATUS carrying the MAV_SYS_STATUS_PREARM_CHECK bit in `onboard_control_sensors_present`
  (ArduPilot sets it): armable exactly when the bit is set in `onboard_control_sensors_health`
  (the vehicle's own verdict, every check included);
- otherwise DroneKit's rule: a GPS fix better than 2D (GPS_RAW_INT) and EKF_STATUS_REPORT
  saying the attitude, the horizontal velocity and an absolute (or predicted absolute)
  horizontal position are good and the filter is not in constant-position mode.

A vehicle that reports neither (no SYS_STATUS, no EKF_STATUS_REPORT) cannot be asked: the pilot
then tries to arm and reads the refusal, as before.
"""

from __future__ import annotations

from mavclient.errors import LinkError
from protocol.mavlink import mavlink

PREARM_BIT = mavlink.MAV_SYS_STATUS_PREARM_CHECK
GPS_BIT = mavlink.MAV_SYS_STATUS_SENSOR_GPS
AHRS_BIT = mavlink.MAV_SYS_STATUS_AHRS
EKF_NEEDED = (mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ)
EKF_POSITION = (mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_PRED_POS_HORIZ_ABS)


class PrearmHealth:
    """Collects one vehicle's health messages (a VehicleLink listener) and judges them as DroneKit does."""

    def __init__(self, system: int, component: int) -> None:
        self.system, self.component = system, component
        self.sys_status = None
        self.ekf = None
        self.gps_fix: int | None = None

    def __call__(self, msg) -> None:
        """Take the newest SYS_STATUS, EKF_STATUS_REPORT and GPS_RAW_INT of the vehicle."""
        if msg.get_srcSystem() != self.system or msg.get_srcComponent() != self.component:
            return
        kind = msg.get_type()
        if kind == "SYS_STATUS":
            self.sys_status = msg
        elif kind == "EKF_STATUS_REPORT":
            self.ekf = msg
        elif kind == "GPS_RAW_INT":
            self.gps_fix = int(msg.fix_type)

    @property
    def reported(self) -> bool:
        """True once the vehicle said anything about its health."""
        return self.sys_status is not None or self.ekf is not None

    @property
    def has_prearm_bit(self) -> bool:
        """True when the vehicle reports its own pre-arm verdict in SYS_STATUS."""
        s = self.sys_status
        return s is not None and bool(s.onboard_control_sensors_present & PREARM_BIT)

    def ready(self) -> bool:
        """True when arming should pass (the vehicle's pre-arm bit, or DroneKit's GPS and EKF rule)."""
        if self.has_prearm_bit:
            return bool(self.sys_status.onboard_control_sensors_health & PREARM_BIT)
        return not self.failing()

    def failing(self) -> list[str]:
        """What still keeps the vehicle from arming, in words (empty when nothing known fails)."""
        out = []
        s = self.sys_status
        if s is not None:
            health, present = s.onboard_control_sensors_health, s.onboard_control_sensors_present
            if present & PREARM_BIT and not health & PREARM_BIT:
                out.append("SYS_STATUS pre-arm check failing")
            if present & GPS_BIT and not health & GPS_BIT:
                out.append("GPS unhealthy")
            if present & AHRS_BIT and not health & AHRS_BIT:
                out.append("AHRS/EKF unhealthy")
        if self.gps_fix is not None and self.gps_fix < mavlink.GPS_FIX_TYPE_3D_FIX:
            out.append(f"GPS fix type {self.gps_fix} (3D needed)")
        e = self.ekf
        if e is not None:
            flags = int(e.flags)
            if flags & EKF_NEEDED != EKF_NEEDED or not flags & EKF_POSITION \
                    or flags & mavlink.EKF_CONST_POS_MODE:
                out.append(f"EKF flags 0x{flags:x} (no absolute horizontal position yet)")
        elif s is None:
            out.append("no SYS_STATUS or EKF_STATUS_REPORT received")
        return out


HEALTH_MESSAGES = ("SYS_STATUS", "EKF_STATUS_REPORT", "GPS_RAW_INT")
REQUEST_WAIT_S = 2.0
"""Wall-clock seconds to wait for a requested message before asking again (a lossy link loses some)."""


def wait_armable(link, sim_timeout: float = 30.0, silent_s: float = 5.0) -> None:
    """Let `link`'s vehicle run until its health says arming will pass; LinkError after `sim_timeout` (simulated)."""
    health = PrearmHealth(link.target_system, link.target_component)
    start = link.state.time_s
    link.listeners.append(health)
    try:
        if link.in_lockstep:
            _wait_held(link, health, sim_timeout, silent_s)
            return
        # A vehicle that reports no health within `silent_s` cannot be asked: arm and read its refusal.
        link.advance_until(lambda: health.ready() if health.reported else link.state.time_s - start > silent_s,
                           sim_timeout=sim_timeout, what="the vehicle to become armable", step_s=0.5)
    except LinkError as exc:
        if not str(exc).startswith("timed out"):
            raise  # a silent vehicle: that error says so
        raise LinkError(f"vehicle not armable within {sim_timeout:g} s (simulated): "
                        f"{'; '.join(health.failing()) or 'pre-arm checks failing'}") from None
    finally:
        link.listeners.remove(health)


def _wait_held(link, health: PrearmHealth, sim_timeout: float, silent_s: float) -> None:
    """In lockstep: the health of each held instant, asked for (REQUEST_MESSAGE), then half a second more.

    Why not the streamed messages: which of them arrive within a grant depends on wall-clock pacing,
    so the instant of arming, and the whole seeded flight after it, would differ from run to run.
    """
    start = link.lockstep.clock_ms
    while True:
        for name in HEALTH_MESSAGES:
            if not _request(link, health, name):
                if name == "SYS_STATUS" and (link.lockstep.clock_ms - start) / 1000.0 > silent_s:
                    return  # a vehicle that cannot tell its health: arm and read its refusal
            if name == "SYS_STATUS" and health.has_prearm_bit:
                break  # the vehicle's own verdict: the rest is not needed
        if health.reported and health.ready():
            return
        if link.lockstep.clock_ms - start > sim_timeout * 1000.0:
            raise LinkError(f"timed out after {sim_timeout:g} s (simulated) waiting for the vehicle to become armable")
        link.lockstep.advance(0.5)


def _request(link, health: PrearmHealth, name: str) -> bool:
    """Ask for one health message of this instant and wait for it; False when the vehicle does not send it."""
    attr = {"SYS_STATUS": "sys_status", "EKF_STATUS_REPORT": "ekf", "GPS_RAW_INT": "gps_fix"}[name]
    msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    for _ in range(3):
        result = link.command(mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            return False
        setattr(health, attr, None)  # what came before the answer is of an earlier instant
        try:
            link.wait(lambda: getattr(health, attr) is not None, wall_timeout=REQUEST_WAIT_S,
                      what=f"the requested {name}")
            return True
        except LinkError:
            continue
    return False
