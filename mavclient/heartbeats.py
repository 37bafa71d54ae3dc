"""The pilot's heartbeat, once a wall-clock second from its own thread, as a companion computer sends it.

From a thread, so the pilot stays audible while it computes a decision (the rollout estimates can
take seconds on a busy machine): the vehicle's GCS failsafe and its lockstep silence timeout
(autopilot/mavlink/lockstep.py) then mean "the pilot is gone", never "the pilot is thinking".
Every send of the connection goes through one lock, so the thread's heartbeats and the pilot's
own messages never interleave their sequence numbers or signing timestamps.
"""

from __future__ import annotations

import threading

from protocol.mavlink import send_heartbeat

PERIOD_S = 1.0


def serialise_sends(mav) -> threading.Lock:
    """Make every send of pymavlink connection `mav` hold one lock (returned)."""
    codec = mav.mav
    lock = threading.Lock()
    send = codec.send

    def locked_send(*args, **kwargs):
        with lock:
            return send(*args, **kwargs)

    codec.send = locked_send  # pymavlink's *_send methods call self.send: they all go through here
    return lock


class Heartbeats(threading.Thread):
    """Sends the GCS heartbeat on `mav` every PERIOD_S wall-clock seconds until stop()."""

    def __init__(self, mav, period_s: float = PERIOD_S) -> None:
        super().__init__(name="pilot-heartbeat", daemon=True)
        self.mav = mav
        self.period_s = period_s
        self._halt = threading.Event()
        serialise_sends(mav)

    def run(self) -> None:
        while not self._halt.is_set():
            try:
                send_heartbeat(self.mav)
            except OSError:  # the link went away: nothing to keep alive
                return
            self._halt.wait(self.period_s)

    def stop(self) -> None:
        """End the thread (before the connection is closed)."""
        self._halt.set()
        if self.is_alive() and threading.current_thread() is not self:
            self.join(timeout=2.0)
