"""The estimator's per-axis Kalman filter is the 6-state filterpy filter it replaced, to rounding.

filterpy is the reference here only: the vehicle's filter (autopilot/estimator.py, AxisKalman) is the
same filter written out per (position, velocity) block, because F, B, Q, H and R are block-diagonal per
axis. The reference below is the former implementation (filterpy's KalmanFilter, 6 states, Joseph-form
update), fed exactly what the vehicle's filter is fed.
"""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from autopilot.estimator import Estimator, EstimatorConfig
from autopilot.modes import GUIDED
from autopilot.vehicle import Vehicle

TOL = 1e-12


class FilterpyReference:
    """The reference filter: filterpy's 6-state KalmanFilter with the block-diagonal matrices."""

    def __init__(self, config: EstimatorConfig) -> None:
        self.config = config
        self.kf = KalmanFilter(dim_x=6, dim_z=6, dim_u=3)
        self.kf.x = np.zeros(6)
        self.kf.P = np.eye(6) * 100.0
        self.has_position = False

    def predict(self, u: tuple[float, float, float], t: float) -> None:
        """Predict over t seconds (already rounded as the estimator rounds it) with mean acceleration u."""
        kf = self.kf
        kf.F = np.eye(6)
        kf.F[0, 3] = kf.F[1, 4] = kf.F[2, 5] = t
        kf.B = np.zeros((6, 3))
        for i in range(3):
            kf.B[i, i] = 0.5 * t * t
            kf.B[3 + i, i] = t
        kf.Q = kf.B @ kf.B.T * self.config.accel_noise_mps2 ** 2 + np.eye(6) * 1e-6
        kf.predict(u=np.array(u))

    def update_gps(self, north: float, east: float, vn: float, ve: float, vd: float,
                   baro_down: float | None) -> None:
        """GPS (with baro when given), first fix included, as the estimator did it."""
        c, kf = self.config, self.kf
        p2, v2, b2 = c.gps_pos_noise_m ** 2, c.gps_vel_noise_mps ** 2, c.baro_noise_m ** 2
        if not self.has_position:
            kf.x[0], kf.x[1] = north, east
            kf.x[3:6] = (vn, ve, vd)
            kf.P = np.diag([p2, p2, kf.P[2, 2], v2, v2, v2])
            self.has_position = True
        if baro_down is not None:
            kf.update(np.array([north, east, baro_down, vn, ve, vd]), R=np.diag([p2, p2, b2, v2, v2, v2]),
                      H=np.eye(6))
        else:
            h = np.zeros((5, 6))
            h[0, 0] = h[1, 1] = h[2, 3] = h[3, 4] = h[4, 5] = 1.0
            kf.update(np.array([north, east, vn, ve, vd]), R=np.diag([p2, p2, v2, v2, v2]), H=h)

    def update_baro(self, down: float) -> None:
        """Barometer alone."""
        h = np.zeros((1, 6))
        h[0, 2] = 1.0
        self.kf.update(np.array([down]), R=np.array([[self.config.baro_noise_m ** 2]]), H=h)


def _mirror(est: Estimator) -> tuple[FilterpyReference, list[float]]:
    """Make every filter step of `est` also run in a filterpy reference; returns it and the worst gap so far."""
    ref = FilterpyReference(est.config)
    worst = [0.0]
    real_gps, real_baro = est.update_gps, est.update_baro

    def feed_predict() -> None:
        t = est._acc_t
        if t > 0.0:
            s = est._acc_sum
            ref.predict((s[0] / t, s[1] / t, s[2] / t), round(t, 6))

    def compare() -> None:
        gap_x = np.max(np.abs(est.kf.x - ref.kf.x))
        gap_p = np.max(np.abs(est.kf.P - ref.kf.P) / np.maximum(1.0, np.abs(ref.kf.P)))
        worst[0] = max(worst[0], float(gap_x), float(gap_p))

    def update_gps(north, east, vn, ve, vd, baro_down=None):
        feed_predict()
        ref.update_gps(north, east, vn, ve, vd, baro_down)
        real_gps(north, east, vn, ve, vd, baro_down)
        compare()

    def update_baro(down):
        feed_predict()
        ref.update_baro(down)
        real_baro(down)
        compare()

    est.update_gps, est.update_baro = update_gps, update_baro
    return ref, worst


def test_flight_matches_filterpy():
    """A real flight (boot without fix, takeoff, moves, a GPS dropout and its return): same estimate, same P."""
    v = Vehicle()
    ref, worst = _mirror(v.estimator)
    v.run_for(2.5)
    assert v.set_mode(GUIDED).ok and v.arm().ok and v.takeoff(4.0).ok
    v.run_for(6.0)
    for n, e in ((3.0, 1.0), (3.0, 4.0), (0.0, 4.0)):
        assert v.set_position_target_local(n, e, -4.0).ok
        v.run_for(3.0)
    v.params.set("SIM_GPS_DISABLE", 1)  # baro-only updates, growing horizontal covariance
    v.run_for(3.0)
    v.params.set("SIM_GPS_DISABLE", 0)
    v.run_for(3.0)
    assert v.estimator.gps_updates > 90 and ref.has_position
    assert worst[0] < TOL


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_sequences_match_filterpy(seed):
    """Random inputs, intervals and measurement kinds (GPS without baro too), other noise settings."""
    rng = np.random.default_rng(seed)
    cfg = EstimatorConfig(gps_pos_noise_m=0.2, gps_vel_noise_mps=0.3, baro_noise_m=0.5, accel_noise_mps2=1.5)
    est = Estimator(cfg, 1.0 / 30.0)
    ref, worst = _mirror(est)
    for _ in range(400):
        for _ in range(int(rng.integers(1, 12))):
            est.predict(tuple(rng.normal(0.0, 2.0, 3)), float(rng.choice((1 / 60, 1 / 30, 1 / 24))))
        z = rng.normal(0.0, 5.0, 6)
        kind = rng.integers(3)
        if kind == 0:
            est.update_gps(*z[:5], baro_down=float(z[5]))
        elif kind == 1:
            est.update_gps(*z[:5])
        else:
            est.update_baro(float(z[5]))
    assert worst[0] < TOL
