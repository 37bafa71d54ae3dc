"""The lockstep loop: physics steps, then the MAVLink endpoint, paced to a speedup.

Simulation time only advances in the Vehicle's physics ticks; the endpoint is serviced
between batches of ``service_every`` ticks, one control period of the vehicle (20 Hz of
simulated time by default), so a command is seen by the next control step whatever the
speedup (it could not act sooner), and every message carries simulation time.

``speedup``: 1 = real time, N = N times real time, ``None`` = as fast as the CPU allows
(``--speedup max``). When ahead of the wall clock the loop waits in ``select()`` on the
links' sockets, so it still answers at once while it waits. A slow step never makes the
simulation jump: if the loop falls behind it simply runs late (no catching-up burst larger
than ``MAX_LAG_S``).

Lockstep with the agent (autopilot/mavlink/lockstep.py): once a client has granted simulated
time, the loop runs only within its grants and holds in between, still servicing the endpoint
(commands, parameters, heartbeats) in wall-clock time; ``lockstep_boot_s`` > 0 holds from boot
until the first grant (``xdrone vehicle --lockstep``), so a seeded flight repeats exactly.
While a grant runs, the endpoint is serviced after a batch only once ``GRANT_SERVICE_S`` of wall
time has passed since the last service (at --speedup max a control period takes about 0.2 ms): the
lockstep client sends nothing while its grant runs, and the grant's own end (arrival, the time
reached) is checked after every batch, so the flight is the same; other links are answered within
that millisecond, and streams are capped in wall-clock time anyway (autopilot/mavlink/streams.py).
Servicing three links after every batch cost a mission's vehicle about a tenth of its time.

Stopping: ``request_stop()`` (called by the SIGINT/SIGTERM handlers that ``install_signal_handlers``
sets up, or by another thread) ends ``run()`` after the current step; the caller closes the
endpoint.
"""

from __future__ import annotations

import select
import signal
import time
from typing import Callable

from protocol.stop_flag import StopFlag

SERVICE_HZ_SIM = 60.0
"""How often (simulated) the endpoint is serviced when the vehicle does not say its control period."""
MAX_LAG_S = 0.25
"""The pacing target never lags the wall clock by more than this (no long catch-up bursts)."""
GRANT_SERVICE_S = 0.001
"""While a lockstep grant runs: wall-clock seconds between two services of the endpoint, at most."""


class Runner:
    """Steps a vehicle in lockstep with its endpoint at a given speedup."""

    def __init__(self, vehicle, endpoint, speedup: float | None = 1.0, physics_dt: float | None = None,
                 clock: Callable[[], float] = time.monotonic, lockstep_boot_s: float = 0.0) -> None:
        if speedup is not None and not (speedup > 0):
            raise ValueError(f"speedup must be positive or max, got {speedup!r}")
        self.vehicle = vehicle
        self.endpoint = endpoint
        self.speedup = speedup
        self.clock = clock
        self.dt = dt = physics_dt or getattr(vehicle, "dt", None) or 1.0 / 240.0
        period = getattr(vehicle, "ctrl_dt", None) or 1.0 / SERVICE_HZ_SIM
        self.service_every = max(1, int(round(period / dt)))
        self.stop_flag = StopFlag()  # set from a signal handler: no lock (protocol/stop_flag.py)
        self.steps = 0
        self.wall_elapsed = 0.0
        self.held_s = 0.0
        """Wall-clock seconds spent holding for a lockstep client."""
        self.lockstep = getattr(getattr(endpoint, "commands", None), "lockstep", None)
        if self.lockstep is not None:
            self.lockstep.hold_at_boot(lockstep_boot_s)

    def request_stop(self) -> None:
        """Ask run() to return after the current step (thread- and signal-safe)."""
        self.stop_flag.set()

    @property
    def stopping(self) -> bool:
        """True once a stop was requested."""
        return self.stop_flag.requested

    def run(self, sim_seconds: float | None = None, until: Callable[[], bool] | None = None) -> None:
        """Run until stopped, for `sim_seconds` of simulated time, or until `until()` is true."""
        vehicle, endpoint, clock = self.vehicle, self.endpoint, self.clock
        speedup = self.speedup
        every = self.service_every
        batch = getattr(vehicle, "run_for", None)
        batch_s = every * self.dt
        sim0 = vehicle.time_s
        wall0 = clock()
        start = wall0
        end_sim = None if sim_seconds is None else sim0 + sim_seconds - 1e-9
        endpoint.service()
        n = 0
        lockstep = self.lockstep
        serviced = wall0
        while not self.stop_flag.requested:
            if lockstep is not None and lockstep.holding():
                held = self._hold(lockstep)
                wall0 += held  # no catching up on the time held
                continue
            if batch is not None:
                batch(batch_s)  # the Vehicle's fast path: `every` physics ticks
            else:
                for _ in range(every):
                    vehicle.step()
            n += every
            if lockstep is None:
                endpoint.service()
            else:
                if not lockstep.running:
                    endpoint.service()
                else:
                    now = clock()
                    if now - serviced >= GRANT_SERVICE_S:
                        endpoint.service()
                        serviced = now
                lockstep.after_batch()
            if until is not None and until():
                break
            sim = vehicle.time_s
            if end_sim is not None and sim >= end_sim:
                break
            if speedup is not None:
                now = clock()
                target = wall0 + (sim - sim0) / speedup
                if target > now:
                    self._wait(target)
                elif now - target > MAX_LAG_S:
                    # fell behind (slow machine): re-anchor rather than burst to catch up
                    wall0 += now - target - MAX_LAG_S
        endpoint.service()
        self.steps += n
        self.wall_elapsed += clock() - start

    def _hold(self, lockstep) -> float:
        """Hold simulated time while the lockstep client decides; returns the wall seconds held."""
        endpoint, clock = self.endpoint, self.clock
        start = clock()
        while not self.stop_flag.requested and lockstep.holding():
            timeout = lockstep.poll_held()
            if not lockstep.holding():
                break
            fds = endpoint.fds()
            try:
                if fds:
                    select.select(fds, [], [], timeout)
                else:
                    time.sleep(timeout)
            except (OSError, ValueError):  # a socket closed under us
                time.sleep(0.001)
            endpoint.service()  # packets, and the protocols' wall-clock timers
        held = clock() - start
        self.held_s += held
        return held

    def _wait(self, target: float) -> None:
        """Sleep until wall time `target`, servicing the endpoint whenever a packet arrives."""
        endpoint, clock = self.endpoint, self.clock
        while not self.stop_flag.requested:
            remaining = target - clock()
            if remaining <= 0:
                return
            fds = endpoint.fds()
            if fds:
                try:
                    ready, _, _ = select.select(fds, [], [], min(remaining, 0.05))
                except (OSError, ValueError):  # a socket closed under us
                    ready = []
                    time.sleep(min(remaining, 0.001))
                if ready:
                    endpoint.service()
            else:
                time.sleep(min(remaining, 0.05))


def install_signal_handlers(runner: Runner) -> None:
    """SIGINT (Ctrl-C) and SIGTERM stop the runner cleanly instead of raising mid-step."""
    runner.stop_flag.on_signals(signal.SIGINT, signal.SIGTERM)


def parse_speedup(text: str) -> float | None:
    """'max' -> None, else a positive number; ValueError with one line when bad."""
    t = str(text).strip().lower()
    if t in ("max", "inf"):
        return None
    try:
        v = float(t)
    except ValueError:
        raise ValueError(f"--speedup must be a positive number or 'max', got {text!r}") from None
    if not (v > 0) or v != v or v == float("inf"):
        raise ValueError(f"--speedup must be a positive number or 'max', got {text!r}")
    return v
