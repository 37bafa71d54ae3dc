"""The old name of mavlink_support, kept only while bench/faults_fuzz.py imports it (no tests here)."""

from mavlink_support import vehicle_alive, wait_msg  # noqa: F401
