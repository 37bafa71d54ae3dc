"""The EKF failsafe check, as ArduCopter's ekf_check.cpp runs it at 10 Hz (safety.py reacts).

A check fails when the estimator has no horizontal position (it gave up dead reckoning, see
estimator.DEAD_RECKON_S) or its variances are over FS_EKF_THRESH (the velocity ratio at twice the
threshold, or velocity and position both at it: ArduCopter's rule without a compass). Ten failed
checks in a row (1 s) declare the failsafe ("EKF variance"); passed checks count back down and at
zero clear it ("EKF Failsafe Cleared"). Nothing is checked before the estimate has once passed.
"""

from __future__ import annotations

ITERATIONS = 10
"""Failed checks in a row that declare the failsafe (1 s at 10 Hz, ArduCopter's EKF_CHECK_ITERATIONS_MAX)."""


def over_threshold(vel_ratio: float, pos_ratio: float, thresh: float) -> bool:
    """ArduCopter's ekf_over_threshold without a compass: velocity at twice the threshold, or both at it."""
    if thresh <= 0:
        return False
    return vel_ratio >= 2.0 * thresh or (vel_ratio >= thresh and pos_ratio >= thresh)


class EkfCheck:
    """Counts failed checks; `update` returns 'failsafe' or 'cleared' on a change, else None."""

    def __init__(self) -> None:
        self.fail_count = 0
        self.bad = False
        self.has_ever_passed = False

    def update(self, has_position: bool, over: bool) -> str | None:
        """One 10 Hz check."""
        passed = has_position and not over
        self.has_ever_passed |= passed
        if not self.has_ever_passed:
            return None
        if not passed:
            if not self.bad:
                self.fail_count += 1
                if self.fail_count >= ITERATIONS:
                    self.fail_count = ITERATIONS
                    self.bad = True
                    return "failsafe"
            return None
        if self.fail_count > 0:
            self.fail_count -= 1
            if self.bad and self.fail_count == 0:
                self.bad = False
                return "cleared"
        return None
