"""The lockstep runner: pacing to a speedup, as fast as possible, stopping."""

from __future__ import annotations

import threading
import time

import pytest

from autopilot.runner import Runner


class FakeVehicle:
    dt = 1.0 / 240.0

    def __init__(self):
        self.ticks = 0

    @property
    def time_s(self):
        return self.ticks * self.dt

    def run_for(self, seconds):
        self.ticks += int(round(seconds / self.dt))


class FakeEndpoint:
    def __init__(self):
        self.services = 0

    def service(self):
        self.services += 1

    def fds(self):
        return []


@pytest.mark.parametrize("speedup", [10.0, 50.0])
def test_paced_speedup(speedup):
    v, ep = FakeVehicle(), FakeEndpoint()
    r = Runner(v, ep, speedup)
    t0 = time.monotonic()
    r.run(sim_seconds=2.0)
    wall = time.monotonic() - t0
    assert v.time_s == pytest.approx(2.0, abs=0.02)
    assert wall == pytest.approx(2.0 / speedup, rel=0.3, abs=0.03)
    assert ep.services >= 2.0 * 60  # about 60 Hz of simulated time


def test_max_speed_and_stop_from_another_thread():
    v, ep = FakeVehicle(), FakeEndpoint()
    r = Runner(v, ep, None)
    threading.Timer(0.2, r.request_stop).start()
    t0 = time.monotonic()
    r.run()
    assert time.monotonic() - t0 < 2.0 and r.stopping
    assert v.time_s > 20.0  # far faster than real time


def test_until_and_bad_speedup():
    v, ep = FakeVehicle(), FakeEndpoint()
    Runner(v, ep, None).run(until=lambda: v.time_s >= 1.0)
    assert 1.0 <= v.time_s < 1.1
    with pytest.raises(ValueError):
        Runner(v, ep, 0)
