"""A launcher's child that is sent Ctrl-C while it is still starting (importing) ends at once, with no traceback.

A launcher stopped just after starting its children sends them SIGINT during their imports.
pymavlink's mavextra imports numpy under a bare `except:`, which swallowed such a SIGINT: the station
then ran on until the launcher's SIGTERM 10 s later (6 of 25 start-up instants), and a
SIGINT that landed before `xdrone.cli.main` printed a traceback.
"""

from __future__ import annotations

import signal
import subprocess
import time

import pytest

from xdrone.scenario.processes import Child

END_S = 5.0
"""Wall-clock seconds a command may take to end after Ctrl-C (each measured at 0.03-0.7 s)."""
MODEL = "mission_files/models/non-episodic-history/model.zip"


def _args(command: str, tmp_path) -> list[str]:
    return {"station": ["station", "--connect", "udpout:127.0.0.1:9", "--no-console", "--tlog", str(tmp_path / "s.tlog")],
            "fly": ["fly", "--model", MODEL, "--connect", "udpout:127.0.0.1:9", "--task", "non-episodic"]}[command]


def _startup_s(args: list[str], log) -> float:
    """Wall-clock seconds from spawn to the command's first line of output (its imports done)."""
    child = Child("probe", args, log)
    t0 = time.monotonic()
    try:
        while not log.read_text().strip():  # a hang here is a failed test: pytest's per-test timeout
            time.sleep(0.01)
        return time.monotonic() - t0
    finally:
        child.stop(timeout=5.0)


# The pilot's start-up is 3-5 s of imports and the model load: its two instants are the spawn itself and about
# halfway, inside DQN.load (where torch's lazy imports wrapped a Ctrl-C as a RuntimeError); the station's twelve
# span the pymavlink import, whose bare `except:` swallowed it.
@pytest.fixture
def launched_from_a_script():
    """This process ignores SIGINT while it starts the children, as a shell without job control starts a
    background command (`xdrone mission ... &` in a script): the children inherit the ignored disposition."""
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@pytest.mark.parametrize("command, instants", [("station", 12), ("fly", 2)])
def test_ctrl_c_during_start_up_ends_the_command_at_once(tmp_path, command, instants):
    _ctrl_c_at_instants(tmp_path, command, instants)


def test_a_launcher_started_with_ctrl_c_ignored_still_stops_its_children_with_it(tmp_path, launched_from_a_script):
    # Without the fix the station runs on at every instant (as in a fresh-clone run started in the background).
    _ctrl_c_at_instants(tmp_path, "station", 4)


def _ctrl_c_at_instants(tmp_path, command: str, instants: int) -> None:
    args = _args(command, tmp_path)
    ready = _startup_s(args, tmp_path / "probe.log")
    slow = []
    for k in range(instants):  # spread over the start-up, from the spawn itself towards the first line
        delay = ready * k / instants
        log = tmp_path / f"{k}.log"
        child = Child(command, args, log)
        try:
            time.sleep(delay)
            t0 = time.monotonic()
            child.proc.send_signal(signal.SIGINT)
            try:
                child.proc.wait(END_S)
            except subprocess.TimeoutExpired:
                slow.append(f"{delay:.2f} s: still running {END_S:g} s after Ctrl-C")
                continue
            took = time.monotonic() - t0
        finally:
            code = child.stop(timeout=5.0)
        text = log.read_text()
        # -SIGINT is what a shell shows as 130 too: CPython ends itself so when a Ctrl-C it handled had hit an
        # exec() inside a library's import (its "unhandled KeyboardInterrupt" flag is not reset in 3.11).
        if "Traceback" in text or code not in (0, 130, -signal.SIGINT) or "interrupted" not in text and code:
            slow.append(f"{delay:.2f} s: exit {code}, {text.strip()[-300:]}")
        elif took > END_S:
            slow.append(f"{delay:.2f} s: took {took:.1f} s")
    assert not slow, f"{command} (start-up {ready:.2f} s) after Ctrl-C at: " + "; ".join(slow)
