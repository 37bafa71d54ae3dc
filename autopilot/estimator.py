"""Position/velocity estimation: a Kalman filter fusing the IMU (prediction) with GPS and barometer.

State x = [north, east, down, v_north, v_east, v_down] in the local NED frame (metres, m/s).
The IMU's specific force, rotated to NED by the AHRS attitude and with gravity added back, is
the control input of the prediction; GPS position/velocity and the barometric altitude are
the measurements. Attitude itself comes from the AHRS (the IMU's attitude solution), as it
does in ArduPilot's EKF output to the controllers.

Two rates, like ArduPilot's EKF3 and its output predictor: the Kalman filter proper (predict
with the IMU acceleration averaged over the interval, then update) runs when a GPS/baro
sample arrives (5 Hz by default); between samples an output predictor integrates each IMU sample
(at the control rate) from the filter's latest state, so the controllers always see a current estimate.
This keeps the filter's work at the GPS rate, which is what lets the whole vehicle run far faster than
real time (the filter at 60 Hz cost as much as the controller). The filter is the 6-state one, written out
as three independent 2-state blocks (AxisKalman): the same arithmetic without numpy, or filterpy's import of scipy.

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


class AxisKalman:
    """The Kalman filter of x = [n, e, d, vn, ve, vd] as three independent (position, velocity) filters.

    F, B, Q, H and R are all block-diagonal per axis (constant-acceleration model driven by the
    IMU, measurements of position and velocity on each axis, independent noises), and the
    covariance starts diagonal, so the 6-state filter never couples two axes: this is the same
    filter written out per 2x2 block, Joseph-form update as filterpy's (tests/test_autopilot_estimator_filter.py
    holds it to filterpy's KalmanFilter to ~1e-12). Per axis the covariance is (a, b, c) =
    (var p, cov p v, var v). Plain floats: a GPS update costs a fraction of the numpy calls.
    """

    def __init__(self) -> None:
        self.xs = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
        self.Ps = [(100.0, 0.0, 100.0)] * 3
        self.q = 0.25
        """Variance of the acceleration noise, (m/s/s)^2."""
        self._dt = -1.0
        self._qs = (0.0, 0.0, 0.0)

    @property
    def x(self) -> np.ndarray:
        """The state as the 6-vector [n, e, d, vn, ve, vd]."""
        xs = self.xs
        return np.array([xs[0][0], xs[1][0], xs[2][0], xs[0][1], xs[1][1], xs[2][1]])

    @property
    def P(self) -> np.ndarray:
        """The 6x6 covariance (zero between axes)."""
        P = np.zeros((6, 6))
        for k, (a, b, c) in enumerate(self.Ps):
            P[k, k], P[k, k + 3], P[k + 3, k], P[k + 3, k + 3] = a, b, b, c
        return P

    def pos_var(self, k: int) -> float:
        """Position variance of axis k."""
        return self.Ps[k][0]

    def vel_var(self, k: int) -> float:
        """Velocity variance of axis k."""
        return self.Ps[k][2]

    def predict(self, u: tuple[float, float, float], t: float) -> None:
        """x = F x + B u, P = F P F' + Q over t seconds (per axis F = [[1, t], [0, 1]], B = [t^2/2, t])."""
        if t != self._dt:  # the interval repeats (the GPS period), so Q is cached
            q, t2 = self.q, t * t
            # Q = B B' q + 1e-6 I: a little extra so the filter never becomes overconfident of its integration
            self._qs = (q * t2 * t2 / 4.0 + 1e-6, q * t2 * t / 2.0, q * t2 + 1e-6)
            self._dt = t
        h = 0.5 * t * t
        qa, qb, qc = self._qs
        Ps = self.Ps
        for k in range(3):
            x = self.xs[k]
            a, b, c = Ps[k]
            uk = u[k]
            x[0] = x[0] + t * x[1] + h * uk
            x[1] = x[1] + t * uk
            tc = t * c
            Ps[k] = (a + t * (b + b + tc) + qa, b + tc + qb, c + qc)

    def set_q(self, q: float) -> None:
        """New acceleration noise variance (parameters changed live)."""
        self.q = q
        self._dt = -1.0

    def update_pos(self, k: int, z: float, r: float) -> None:
        """Fuse a position measurement of axis k with variance r."""
        self._update_one(k, 0, z, r)

    def update_vel(self, k: int, z: float, r: float) -> None:
        """Fuse a velocity measurement of axis k with variance r."""
        self._update_one(k, 1, z, r)

    def _update_one(self, k: int, i: int, z: float, r: float) -> None:
        """Fuse a measurement of state i (0 position, 1 velocity) of axis k with variance r: H = e_i."""
        x = self.xs[k]
        a, b, c = self.Ps[k]
        p0, p1 = (a, b) if i == 0 else (b, c)  # P H'
        s = (a if i == 0 else c) + r  # H P H'
        k0, k1 = p0 / s, p1 / s
        y = z - x[i]
        x[0] += k0 * y
        x[1] += k1 * y
        # I - K H: [[1 - k0, 0], [-k1, 1]] for a position, [[1, -k0], [0, 1 - k1]] for a velocity
        m = (1.0 - k0, 0.0, -k1, 1.0) if i == 0 else (1.0, -k0, 0.0, 1.0 - k1)
        self.Ps[k] = _joseph(a, b, c, *m, k0 * k0 * r, k1 * k0 * r, k1 * k1 * r)

    def update_both(self, k: int, zp: float, rp: float, zv: float, rv: float) -> None:
        """Fuse position and velocity of axis k together (variances rp, rv)."""
        x = self.xs[k]
        a, b, c = self.Ps[k]
        sa, sc = a + rp, c + rv
        det = sa * sc - b * b
        ia, ib, ic = sc / det, -b / det, sa / det  # S^-1
        k00, k01 = a * ia + b * ib, a * ib + b * ic
        k10, k11 = b * ia + c * ib, b * ib + c * ic
        y0, y1 = zp - x[0], zv - x[1]
        x[0] += k00 * y0 + k01 * y1
        x[1] += k10 * y0 + k11 * y1
        self.Ps[k] = _joseph(a, b, c, 1.0 - k00, -k01, -k10, 1.0 - k11, k00 * k00 * rp + k01 * k01 * rv,
                             k10 * k00 * rp + k11 * k01 * rv, k10 * k10 * rp + k11 * k11 * rv)


def _joseph(a: float, b: float, c: float, m00: float, m01: float, m10: float, m11: float,
            q00: float, q01: float, q11: float) -> tuple[float, float, float]:
    """The Joseph-form update of a 2x2 covariance [[a, b], [b, c]]: M P M' + K R K' (M = I - K H; q = K R K')."""
    r0, r1 = m00 * a + m01 * b, m00 * b + m01 * c  # first row of M P
    s0, s1 = m10 * a + m11 * b, m10 * b + m11 * c  # second row
    return m00 * r0 + m01 * r1 + q00, m10 * r0 + m11 * r1 + q01, m10 * s0 + m11 * s1 + q11


class Estimator:
    """The navigation filter; `predict` every IMU sample, `update_gps`/`update_baro` when data arrive."""

    def __init__(self, config: EstimatorConfig | None = None, dt: float = 0.1) -> None:
        self.config = config or EstimatorConfig()
        self.kf = AxisKalman()
        self.dt = dt
        self.configure(self.config)
        self.reset()

    def reset(self) -> None:
        """Forget everything: unknown position (large covariance), not settled."""
        self.kf = AxisKalman()
        self.kf.set_q(self.config.accel_noise_mps2 ** 2)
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
        self.kf.set_q(config.accel_noise_mps2 ** 2)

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

    def predict_imu(self, f_body: tuple[float, float, float], att: tuple[float, float, float], dt: float) -> None:
        """`predict` with the acceleration from the accelerometer and the attitude (`accel_ned_from_imu`)."""
        self.predict(self.accel_ned_from_imu(f_body, att[0], att[1], att[2]), dt)

    def _filter_predict(self) -> None:
        """Kalman predict over the time since the last update, with the mean IMU acceleration."""
        t = self._acc_t
        if t <= 0.0:
            return
        s = self._acc_sum
        # the model's interval rounded to 1 us (it was the key of the cached F, B, Q), the mean over the exact one
        self.kf.predict((s[0] / t, s[1] / t, s[2] / t), round(t, 6))
        s[0] = s[1] = s[2] = 0.0
        self._acc_t = 0.0

    def update_gps(self, north: float, east: float, vn: float, ve: float, vd: float,
                   baro_down: float | None = None) -> None:
        """Fuse one GPS solution (horizontal position and 3D velocity), with the baro altitude if given."""
        c = self.config
        kf = self.kf
        self._filter_predict()
        p2, v2 = c.gps_pos_noise_m ** 2, c.gps_vel_noise_mps ** 2
        if not self.has_position:
            # first fix: jump to it instead of dragging the estimate in from (0, 0), with a fresh
            # diagonal covariance (keeping the old cross terms against the new, small variances
            # left P indefinite: a negative height variance one step later)
            kf.xs[0][:] = north, vn
            kf.xs[1][:] = east, ve
            kf.xs[2][1] = vd
            kf.Ps = [(p2, 0.0, v2), (p2, 0.0, v2), (kf.Ps[2][0], 0.0, v2)]
            self.has_position = True
        kf.update_both(0, north, p2, vn, v2)
        kf.update_both(1, east, p2, ve, v2)
        if baro_down is not None:
            kf.update_both(2, baro_down, c.baro_noise_m ** 2, vd, v2)
        else:
            kf.update_vel(2, vd, v2)
        self.gps_updates += 1
        self.since_gps_s = 0.0
        self._publish()

    def update_baro(self, down: float) -> None:
        """Fuse one barometric altitude, given as local down (metres)."""
        self._filter_predict()
        self.kf.update_pos(2, down, self.config.baro_noise_m ** 2)
        self._publish()

    def _publish(self) -> None:
        xs = self.kf.xs
        self.pos = [xs[0][0], xs[1][0], xs[2][0]]
        self.vel = [xs[0][1], xs[1][1], xs[2][1]]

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
        kf = self.kf
        return math.sqrt(max(kf.pos_var(0), kf.pos_var(1))) < c.settle_pos_sigma_m

    @property
    def pos_sigma(self) -> tuple[float, float]:
        """1-sigma horizontal and vertical position uncertainty, m."""
        kf = self.kf
        return math.sqrt(max(kf.pos_var(0), kf.pos_var(1))), math.sqrt(kf.pos_var(2))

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
        (a0, _, c0), (a1, _, c1), (a2, _, c2) = self.kf.Ps  # checked at 10 Hz: plain reads
        gate = self.config.settle_pos_sigma_m
        vel = math.sqrt(max(c0, c1, c2)) / VEL_GATE_MPS
        return vel, math.sqrt(max(a0, a1)) / gate, math.sqrt(a2) / gate
