"""Fixtures shared by several test modules (pytest loads this file before them)."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs_support import MavProxy, Observer
from mavlink_support import InProcess, VehicleProcess


@pytest.fixture
def sim():
    """A vehicle and its endpoint stepped in the test's thread, with one pymavlink client on real UDP."""
    s = InProcess()
    try:
        yield s
    finally:
        s.close()


@pytest.fixture
def vehicle_process():
    """Starts `VehicleProcess(*options, **kw)` (`xdrone vehicle` ready on free ports); every one stopped after the test."""
    started: list[VehicleProcess] = []

    def start(*options: str, **kw) -> VehicleProcess:
        started.append(VehicleProcess(*options, **kw))
        return started[-1]

    yield start
    for veh in started:
        veh.stop()


@pytest.fixture
def observer():
    """Opens `Observer(port, key=None)` ground stations on a vehicle's links; every one is closed after the test."""
    opened: list[Observer] = []

    def open_observer(port: int, key: bytes | None = None) -> Observer:
        opened.append(Observer(port, key))
        return opened[-1]

    yield open_observer
    for obs in opened:
        obs.close()


@pytest.fixture
def mavproxy():
    """Starts `MavProxy(master, cwd)` at its prompt; every one is closed (or killed) after the test."""
    started: list[MavProxy] = []

    def start(master: str, cwd: Path) -> MavProxy:
        started.append(MavProxy(master, cwd))
        return started[-1]

    yield start
    for mp in started:
        mp.close()
