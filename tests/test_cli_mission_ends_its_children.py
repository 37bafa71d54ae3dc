"""A stopped `xdrone mission` launcher ends all its children; a child that dies ends the mission."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from xdrone.scenario.processes import XDRONE

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "non-episodic-history" / "model.zip"
ROLES = {"vehicle": "vehicle", "station": "station", "pilot": "fly"}

LONG_MISSION = f"""
[mission]
name = "orphans"
task = "non-episodic"
model = "{MODEL}"
timeout_s = 600
[flight]
start = [20, 20]
[run]
steps = 100000
"""


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process, or None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text.rsplit(")", 1)[1].split()  # the command name may hold spaces and brackets
    return fields[0], int(fields[1])


def _alive(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")  # a zombie has ended; only its exit status is left


def children_by_role(parent: int) -> dict[str, int]:
    """The launcher's children found by a /proc scan, keyed by vehicle / station / pilot."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        st = _stat(int(entry.name))
        if st is None or st[1] != parent:
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        words = [a.decode(errors="replace") for a in argv]
        for role, sub in ROLES.items():
            if "xdrone.cli" in words and sub in words:
                found[role] = int(entry.name)
    return found


def start_mission(tmp_path: Path) -> tuple[subprocess.Popen, dict[str, int]]:
    """Start `xdrone mission` on a long run; return it and its three children once all are running."""
    path = tmp_path / "m.toml"
    path.write_text(LONG_MISSION)
    log = (tmp_path / "launcher.log").open("w")
    proc = subprocess.Popen([*XDRONE, "mission", str(path), "--out", str(tmp_path / "out"), "--no-review"],
                            stdout=log, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    kids: dict[str, int] = {}
    while time.monotonic() < deadline and proc.poll() is None:
        kids = children_by_role(proc.pid)
        if len(kids) == 3:
            return proc, kids
        time.sleep(0.2)
    proc.kill()
    proc.wait(10)
    raise AssertionError(f"the mission's three children did not start: {kids}; "
                         f"{(tmp_path / 'launcher.log').read_text()[-2000:]}")


def wait_gone(pids: dict[str, int], timeout: float) -> dict[str, int]:
    """Children still running after `timeout` wall-clock seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        left = {k: p for k, p in pids.items() if _alive(p)}
        if not left:
            return {}
        time.sleep(0.1)
    return {k: p for k, p in pids.items() if _alive(p)}


def _cleanup(proc: subprocess.Popen, kids: dict[str, int]) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait(10)
    for pid in kids.values():
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)  # a leftover from a failed test: our own child's child, by its pid


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_signal_to_the_launcher_ends_every_child(tmp_path, sig):
    proc, kids = start_mission(tmp_path)
    try:
        proc.send_signal(sig)
        code = proc.wait(60)
        left = wait_gone(kids, 15)
        assert not left, f"children left running after {sig.name}: {left}"
        assert code != 0
        text = (tmp_path / "launcher.log").read_text()
        assert "Traceback" not in text
        if sig != signal.SIGINT:
            assert code == 128 + sig and f"stopped by {sig.name}" in text
        else:
            assert code == 130 and "interrupted" in text
    finally:
        _cleanup(proc, kids)


@pytest.mark.parametrize("sig", [signal.SIGINT], ids=lambda s: s.name)
def test_a_burst_of_stop_signals_still_ends_every_child_cleanly(tmp_path, sig):
    """A user hammering Ctrl-C (SIGTERM and SIGHUP take the same handler): a second signal must not cut the cleanup short."""
    proc, kids = start_mission(tmp_path)
    try:
        sent, deadline = 0, time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:  # all through the cleanup, not only before it
            try:
                proc.send_signal(sig)
            except ProcessLookupError:
                break
            sent += 1
            time.sleep(0.002)
        code = proc.wait(5)
        left = wait_gone(kids, 15)
        assert not left, f"children left running after {sent} x {sig.name}: {left}"
        text = (tmp_path / "launcher.log").read_text()
        assert "Traceback" not in text, text[-3000:]
        assert code == (130 if sig == signal.SIGINT else 128 + sig), text[-2000:]
    finally:
        _cleanup(proc, kids)


def test_killed_launcher_takes_its_children_with_it(tmp_path):
    proc, kids = start_mission(tmp_path)
    try:
        proc.kill()  # SIGKILL cannot be caught: the kernel's parent-death signal must end the children
        proc.wait(10)
        assert not wait_gone(kids, 20)
    finally:
        _cleanup(proc, kids)


@pytest.mark.parametrize("victim", ["vehicle", "station"])
def test_a_child_that_dies_ends_the_mission_with_a_report(tmp_path, victim):
    proc, kids = start_mission(tmp_path)
    try:
        os.kill(kids[victim], signal.SIGKILL)
        code = proc.wait(60)
        assert code == 1
        assert not wait_gone(kids, 15)
        text = (tmp_path / "launcher.log").read_text()
        assert f"the {victim} exited with code -9 during the mission" in text and "Traceback" not in text
        report = json.loads((tmp_path / "out" / "report.json").read_text())
        assert not report["passed"] and victim in report["child_failure"]
    finally:
        _cleanup(proc, kids)
