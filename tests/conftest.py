"""Fixtures shared by several test modules (pytest loads this file before them)."""

from __future__ import annotations

import xdrone.cli  # noqa: F401  (first: the pilot's BLAS threads, as every xdrone process runs them)
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from filelock import FileLock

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


@dataclass(frozen=True)
class DemoRun:
    """`xdrone demo --no-console` as `make demo` runs it: its exit code, output and folder (read-only for tests)."""

    returncode: int
    stdout: str
    stderr: str
    out: Path


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory, worker_id) -> DemoRun:
    """The demo flown once for the whole test run: the test processes (pytest-xdist workers) share one run under
    a file lock, since each of its missions takes half a minute and several modules look at the same outputs."""
    base = tmp_path_factory.getbasetemp()
    # the workers' folders lie in this run's own; a run without workers has only its own (its parent outlives it)
    shared = base if worker_id == "master" else base.parent
    done = shared / "demo-run.json"
    with FileLock(str(shared / "demo-run.lock"), timeout=600):
        if not done.exists():
            out = shared / "demo-run"
            res = subprocess.run([sys.executable, "-m", "xdrone.cli", "demo", "--out", str(out), "--no-console"],
                                 capture_output=True, text=True, timeout=400)
            done.write_text(json.dumps({"returncode": res.returncode, "stdout": res.stdout, "stderr": res.stderr,
                                        "out": str(out)}))
    record = json.loads(done.read_text())
    return DemoRun(**{**record, "out": Path(record["out"])})


@pytest.fixture(scope="module")
def local_ray():
    """A Ray on this machine (2 CPUs, the project's worker environment) for one test module, shut down after it."""
    ray = pytest.importorskip("ray")
    from learner.experiments.sweep_ray import WORKER_ENV

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": WORKER_ENV})
    try:
        yield ray
    finally:
        ray.shutdown()
