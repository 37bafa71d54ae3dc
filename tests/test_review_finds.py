"""The review's finds: the run's last decision gets one only where the vehicle's range sensor counted it after that
decision on the vehicle's own clock, whenever its message reached the log."""

from __future__ import annotations

import struct

import pytest

from protocol.mavlink import PILOT_COMPID, PILOT_SYSID, VEHICLE_COMPID, VEHICLE_SYSID, mavlink
from synthetic import decisions, telemetry
from xdrone.review.data import read_review


def _log(path, counted_at_ms: int):
    """Three non-episodic decisions at vehicle times 0, 1 and 2 s; after the last, in the log, the range sensor's
    first message with one find more, stamped `counted_at_ms` on the vehicle's clock."""
    vehicle = mavlink.MAVLink(None, srcSystem=VEHICLE_SYSID, srcComponent=VEHICLE_COMPID)
    pilot = mavlink.MAVLink(None, srcSystem=PILOT_SYSID, srcComponent=PILOT_COMPID)
    usec = 1_700_000_000_000_000
    with open(path, "wb") as f:
        for d in decisions(3, seed=2, task=1):
            assert d.found == 0
            for msg in telemetry(vehicle, d, 6) + [d.encode(pilot)]:
                usec += 1000
                f.write(struct.pack(">Q", usec) + msg.pack(pilot if msg.get_type() == "DEBUG_FLOAT_ARRAY" else vehicle))
        late = vehicle.distance_sensor_encode(counted_at_ms, 0, 5657, 300, mavlink.MAV_DISTANCE_SENSOR_UNKNOWN, 1,
                                              mavlink.MAV_SENSOR_ROTATION_NONE, 255)
        f.write(struct.pack(">Q", usec + 1000) + late.pack(vehicle))
    return path


@pytest.mark.parametrize("counted_at_ms, finds", [(2000, 0), (1500, 0), (2600, 1)],
                         ids=["at-the-decision", "before-it", "after-it"])
def test_a_find_counted_before_the_last_decision_is_not_its_move(tmp_path, counted_at_ms, finds):
    r = read_review(_log(tmp_path / "f.tlog", counted_at_ms))
    assert len(r.steps) == 3
    assert sum(f.finds for f in r.flights) == finds
    assert [e.text for e in r.events if e.kind == "find"] == ["mailbox found by step 2's move"] * finds
