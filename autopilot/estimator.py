"""Position/velocity estimation: a filterpy Kalman filter fusing the IMU (prediction) with GPS and barometer.

State x = [north, east, down, v_north, v_east, v_down] in the local NED frame (metres, m/s).
The IMU's specific force, rotated to NED by the AHRS attitude and with gravity added back, is
the control input of the prediction; GPS position/velocity and the barometric altitude are
the measurements. Attitude itself comes from the AHRS (the IMU's attitude solution), as it
does in ArduPilot's EKF output to the controllers.

Two rates, like ArduPilot's EKF3 and its output predictor: the Kalman filter proper (predict
with the IMU acceleration averaged over the interval, then update) runs when a GPS/baro
sample arrives (5 Hz by default); between samples an output predictor integrates each IMU sample
(60 Hz) from the filter's latest state, so the controllers always see a current estimate.
This keeps the numpy work at the GPS rate, which is what lets the whole vehicle run far faster than
real time (the filter at 60 Hz cost as much as the controller).

Without GPS (a dropout, SIM_GPS_DISABLE) the filter dead-reckons on the IMU: the output predictor
integrates the accelerometer as before, the barometer still holds the height, and the horizontal
covariance grows. After DEAD_RECKON_GPS_S without a fix the absolute position is no longer claimed
(EKF_POS_HORIZ_ABS off, `settled` false); after DEAD_RECKON_S the filter gives the horizontal
solution up (velocity and relative position flags off, EKF_CONST_POS_MODE on, `position_ok` false),
which the EKF failsafe (ekf_check.py) turns into a landing one second later. A fix that returns
before that is fused again at once (the grown covariance lets it pull the estimate straight back).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

G = 9.80665

# EKF_STATUS_FLAGS of ArduPilot's dialect (EKF_STATUS_REPORT.flags): autopilot/ does not import the
# MAVLink dialect, so the values it reports are spelled out here
EKF_ATTITUDE = 1
EKF_VELOCITY_HORIZ = 2
EKF_VELOCITY_VERT = 4
EKF_POS_HORIZ_REL = 8
EKF_POS_HORIZ_ABS = 16
EKF_POS_VERT_ABS = 32
EKF_CONST_POS_MODE = 128
EKF_PRED_POS_HORIZ_REL = 256
EKF_PRED_POS_HORIZ_ABS = 512
VEL_GATE_MPS = 1.0
"""Velocity 1-sigma that EKF_STATUS_REPORT's velocity_variance reports as 1.0 (the "bad" level)."""
DEAD_RECKON_GPS_S = 1.0
"""Seconds without a GPS fix after which the estimate is dead reckoning (EKF3 declares it after 1 s)."""
DEAD_RECKON_S = 7.0
"""Seconds of dead reckoning before the horizontal solution is given up (EKF3's 7 s GPS retry time
without airspeed, after which it falls back to a constant position)."""


@dataclass
class EstimatorConfig:
    """Noise assumptions of the filter and when it counts as settled."""

    gps_pos_noise_m: float = 0.05
    gps_vel_noise_mps: float = 0.1
    baro_noise_m: float = 0.1
    accel_noise_mps2: float = 0.5
    settle_gps_updates: int = 5
    """GPS updates after the first fix before the estimate is trusted (pre-arm 'EKF not settled')."""
    settle_pos_sigma_m: float = 0.3

    @classmethod
    def from_params(cls, params) -> "EstimatorConfig":
        """Read the EK3_* noise parameters (the settle criteria keep their defaults)."""
        p = params.get
        return cls(p("EK3_POSNE_M_NSE"), p("EK3_VELNE_M_NSE"), p("EK3_ALT_M_NSE"), p("EK3_ACC_P_NSE"))


class Estimator:
    """The navigation filter; `predict` every IMU sample, `update_gps`/`update_baro` when data arrive."""

    def __init__(self, config: EstimatorConfig | None = None, dt: float = 0.1) -> None:
        self.config = config or EstimatorConfig()
        self.kf = KalmanFilter(dim_x=6, dim_z=5, dim_u=3)
        self.dt = -1.0
        self._set_dt(dt)
        self._h_gps = np.zeros((5, 6))
        self._h_gps[0, 0] = self._h_gps[1, 1] = self._h_gps[2, 3] = self._h_gps[3, 4] = self._h_gps[4, 5] = 1.0
        self._h_baro = np.zeros((1, 6))
        self._h_baro[0, 2] = 1.0
        # GPS and baro arrive together at the GPS rate: one 6-row update is half the cost of two
        self._h_both = np.zeros((6, 6))
        for row, col in enumerate((0, 1, 2, 3, 4, 5)):
            self._h_both[row, col] = 1.0
        self._z6 = np.zeros(6)
        self._u = np.zeros(3)
        self.configure(self.config)
        self.reset()

    def _set_dt(self, dt: float) -> None:
        if dt == self.dt:
            return
        self.dt = dt
        kf = self.kf
        kf.F = np.eye(6)
        kf.F[0, 3] = kf.F[1, 4] = kf.F[2, 5] = dt
        kf.B = np.zeros((6, 3))
        for i in range(3):
            kf.B[i, i] = 0.5 * dt * dt
            kf.B[3 + i, i] = dt
        self._update_q()

    def _update_q(self) -> None:
        q = self.config.accel_noise_mps2 ** 2
        self.kf.Q = self.kf.B @ self.kf.B.T * q / 1.0
        # a little extra so the filter never becomes overconfident of its own integration
        self.kf.Q += np.eye(6) * 1e-6

    def reset(self) -> None:
        """Forget everything: unknown position (large covariance), not settled."""
        self.kf.x = np.zeros(6)
        self.kf.P = np.eye(6) * 100.0
        self.gps_updates = 0
        self.has_position = False
        self.since_gps_s = 0.0
        """Simulated seconds since the last GPS fix was fused."""
        self.pos = [0.0, 0.0, 0.0]
        self.vel = [0.0, 0.0, 0.0]
        self.accel_ned = (0.0, 0.0, 0.0)
        self._acc_sum = [0.0, 0.0, 0.0]
        self._acc_t = 0.0

    def configure(self, config: EstimatorConfig) -> None:
        """Apply new noise assumptions (parameters changed live)."""
        self.config = config
        self._update_q()
        c = config
        p2, v2, b2 = c.gps_pos_noise_m ** 2, c.gps_vel_noise_mps ** 2, c.baro_noise_m ** 2
        self._r6 = np.diag([p2, p2, b2, v2, v2, v2])

    @staticmethod
    def accel_ned_from_imu(f_body: tuple[float, float, float], roll: float, pitch: float,
                           yaw: float) -> tuple[float, float, float]:
        """Kinematic acceleration NED from the accelerometer's specific force and the attitude."""
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        fx, fy, fz = f_body
        # body -> NED direction cosine matrix (3-2-1 Euler) applied to f
        an = cp * cy * fx + (sr * sp * cy - cr * sy) * fy + (cr * sp * cy + sr * sy) * fz
        ae = cp * sy * fx + (sr * sp * sy + cr * cy) * fy + (cr * sp * sy - sr * cy) * fz
        ad = -sp * fx + sr * cp * fy + cr * cp * fz + G
        return an, ae, ad

    def predict(self, accel_ned: tuple[float, float, float], dt: float) -> None:
        """Output predictor: integrate one IMU sample (the filter itself predicts at the next update)."""
        an, ae, ad = accel_ned
        self.accel_ned = accel_ned
        self.since_gps_s += dt
        s = self._acc_sum
        s[0] += an * dt
        s[1] += ae * dt
        s[2] += ad * dt
        self._acc_t += dt
        p, v = self.pos, self.vel
        h = 0.5 * dt * dt
        p[0] += v[0] * dt + an * h
        p[1] += v[1] * dt + ae * h
        p[2] += v[2] * dt + ad * h
        v[0] += an * dt
        v[1] += ae * dt
        v[2] += ad * dt

    def _filter_predict(self) -> None:
        """Kalman predict over the time since the last update, with the mean IMU acceleration."""
        t = self._acc_t
        if t <= 0.0:
            return
        self._set_dt(round(t, 6))  # the interval repeats (6 control steps), so F/B/Q are cached
        u, s = self._u, self._acc_sum
        u[0], u[1], u[2] = s[0] / t, s[1] / t, s[2] / t
        self.kf.predict(u=u)
        s[0] = s[1] = s[2] = 0.0
        self._acc_t = 0.0

    def update_gps(self, north: float, east: float, vn: float, ve: float, vd: float,
                   baro_down: float | None = None) -> None:
        """Fuse one GPS solution (horizontal position and 3D velocity), with the baro altitude if given."""
        c = self.config
        self._filter_predict()
        if not self.has_position:
            # first fix: jump to it instead of dragging the estimate in from (0, 0)
            self.kf.x[0], self.kf.x[1] = north, east
            self.kf.x[3:6] = (vn, ve, vd)
            # a fresh diagonal covariance: keeping the old cross terms against the new, small variances
            # left P indefinite (a negative height variance one step later)
            p2, v2 = c.gps_pos_noise_m ** 2, c.gps_vel_noise_mps ** 2
            self.kf.P = np.diag([p2, p2, self.kf.P[2, 2], v2, v2, v2])
            self.has_position = True
        if baro_down is not None:
            z = self._z6
            z[0], z[1], z[2], z[3], z[4], z[5] = north, east, baro_down, vn, ve, vd
            self.kf.update(z, R=self._r6, H=self._h_both)
        else:
            p2, v2 = c.gps_pos_noise_m ** 2, c.gps_vel_noise_mps ** 2
            z = np.array([north, east, vn, ve, vd])
            self.kf.update(z, R=np.diag([p2, p2, v2, v2, v2]), H=self._h_gps)
        self.gps_updates += 1
        self.since_gps_s = 0.0
        self._publish()

    def update_baro(self, down: float) -> None:
        """Fuse one barometric altitude, given as local down (metres)."""
        self._filter_predict()
        self.kf.update(np.array([down]), R=np.array([[self.config.baro_noise_m ** 2]]), H=self._h_baro)
        self._publish()

    def _publish(self) -> None:
        x = self.kf.x
        self.pos = [float(x[0]), float(x[1]), float(x[2])]
        self.vel = [float(x[3]), float(x[4]), float(x[5])]

    @property
    def dead_reckoning(self) -> bool:
        """True when the position has been known but no GPS fix was fused for DEAD_RECKON_GPS_S."""
        return self.has_position and self.since_gps_s > DEAD_RECKON_GPS_S

    @property
    def position_ok(self) -> bool:
        """True while there is a horizontal solution: known, and not dead reckoning for longer than DEAD_RECKON_S."""
        return self.has_position and self.since_gps_s <= DEAD_RECKON_S

    @property
    def settled(self) -> bool:
        """True once the position is known and its uncertainty is small (and GPS keeps coming)."""
        c = self.config
        if not self.has_position or self.gps_updates < c.settle_gps_updates or self.dead_reckoning:
            return False
        p = self.kf.P
        return math.sqrt(max(p[0, 0], p[1, 1])) < c.settle_pos_sigma_m

    @property
    def pos_sigma(self) -> tuple[float, float]:
        """1-sigma horizontal and vertical position uncertainty, m."""
        p = self.kf.P
        return math.sqrt(max(p[0, 0], p[1, 1])), math.sqrt(p[2, 2])

    def status_flags(self) -> int:
        """EKF_STATUS_REPORT flags as ArduPilot's EKF3 sets them, from this filter's state."""
        flags = EKF_ATTITUDE  # the AHRS attitude comes from the IMU from the start
        if not self.position_ok:
            # no GPS yet, or dead reckoning given up: ArduPilot holds a constant position
            flags |= EKF_CONST_POS_MODE
            if self.has_position:
                flags |= EKF_VELOCITY_VERT | EKF_POS_VERT_ABS  # the barometer still holds the height
            return flags
        flags |= EKF_VELOCITY_HORIZ | EKF_VELOCITY_VERT | EKF_POS_HORIZ_REL | EKF_POS_VERT_ABS | EKF_PRED_POS_HORIZ_REL
        if self.settled:
            flags |= EKF_POS_HORIZ_ABS | EKF_PRED_POS_HORIZ_ABS
        return flags

    def variances(self) -> tuple[float, float, float]:
        """(velocity, horizontal position, vertical position) as EKF_STATUS_REPORT's ratios: 1.0 = the gate.

        The position ratios use the settle threshold as the gate, so the horizontal one is below 1
        exactly when the uncertainty part of ``settled`` holds.
        """
        p = self.kf.P
        gate = self.config.settle_pos_sigma_m
        vel = math.sqrt(max(p[3, 3], p[4, 4], p[5, 5])) / VEL_GATE_MPS
        horiz, vert = self.pos_sigma
        return vel, horiz / gate, vert / gate
