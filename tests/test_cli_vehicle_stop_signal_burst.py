"""A burst of stop signals ends the vehicle: its handler must not take a lock a nested signal waits on.

A SIGKILLed launcher's threads each deliver the kernel's parent-death SIGTERM, so the vehicle gets several
SIGTERMs at once. With threading.Event.set() in the handler, a signal that arrived inside the first handler's
`with cond:` deadlocked the vehicle for good (seen in CI: the vehicle outlived its killed launcher).
"""

from __future__ import annotations

import os
import signal
import subprocess

from lockstep_support import start_held_vehicle
from xdrone.scenario.processes import end_process, free_udp_port


def test_a_burst_of_sigterms_ends_a_held_vehicle():
    proc = start_held_vehicle(free_udp_port())
    try:
        for _ in range(20000):  # a burst: some land while the previous handler is still running
            try:
                os.kill(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                break
        try:
            code = proc.wait(15)
        except subprocess.TimeoutExpired:
            raise AssertionError("the vehicle hung after a burst of SIGTERMs (a lock taken in its signal handler)")
        # Its own handler stops it (0); a SIGTERM after the command has returned ends it at once with 128 + 15
        # (xdrone.cli.entry), or by the default action if it lands before entry installs that handler.
        assert code in (0, 128 + signal.SIGTERM, -signal.SIGTERM), proc.stdout.read()[-2000:]
    finally:
        end_process(proc, 5)
