"""The old name of flight_support, kept only while tests/test_faults_failsafes.py imports it (no tests here)."""

from flight_support import FakeClock, airborne, fly_move, ready  # noqa: F401
