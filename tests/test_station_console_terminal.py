"""The console view in a real terminal (tmux): a question typed into `xdrone station` or `xdrone mission --console`
is answered in the view, the view leaves no repeated borders behind, and the terminal is given back as it was."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from protocol.actions import ACTIONS
from station_support import Pilot
from synthetic import decisions
from xdrone.scenario.processes import free_udp_port

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"
pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="needs tmux, a terminal to type into")
TITLE = "─ explanations ─"


class Terminal:
    """A 130 x 50 terminal (a tmux session on a server of its own) running one shell command."""

    def __init__(self, command: str) -> None:
        self.socket = f"xdrone-test-{uuid.uuid4().hex[:8]}"
        self.tmux = ["tmux", "-L", self.socket]
        # The command's exit code and the terminal settings afterwards, for the test; then hold the pane open.
        script = f"cd {shlex.quote(str(ROOT))} && {command}; echo EXIT=$?; stty -a; sleep 600"
        # pytest-xdist's workers export COLUMNS=80 and LINES=24, which rich takes over the pane's real size
        env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
        subprocess.run([*self.tmux, "new-session", "-d", "-s", "t", "-x", "130", "-y", "50", script], check=True,
                       env=dict(env, PYTHONPATH=str(ROOT), TERM="xterm-256color"))

    def screen(self, history: bool = False) -> str:
        """What the terminal shows (with `history`, also what scrolled off its top)."""
        return subprocess.run([*self.tmux, "capture-pane", "-p", "-t", "t", *(["-S", "-5000"] if history else [])],
                              capture_output=True, text=True, check=True).stdout

    def wait_for(self, pattern: str, timeout: float) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            # the view wraps long lines at the panel's border: match on the text with the borders taken out
            m = re.search(pattern, unwrap(self.screen()))
            if m:
                return m
            time.sleep(0.2)
        raise AssertionError(f"the terminal never showed {pattern!r}; it shows:\n{self.screen()}")

    def type(self, keys: str, enter: bool = False) -> None:
        subprocess.run([*self.tmux, "send-keys", "-t", "t", "-l", keys], check=True)
        if enter:
            subprocess.run([*self.tmux, "send-keys", "-t", "t", "Enter"], check=True)

    def close(self) -> None:
        subprocess.run([*self.tmux, "kill-server"], capture_output=True)


def unwrap(screen: str) -> str:
    """The view's text lines joined across the panel borders (│ ... │), one space per wrap."""
    lines = [ln.strip().strip("│").strip() for ln in screen.splitlines()]
    return " ".join(ln for ln in lines if ln)


def test_a_question_typed_into_the_station_is_answered_and_leaves_no_borders_behind(tmp_path):
    port = free_udp_port()
    term = Terminal(f"{shlex.quote(sys.executable)} -m xdrone.cli station --connect udpin:127.0.0.1:{port} "
                    f"--tlog {shlex.quote(str(tmp_path / 'session.tlog'))}")
    pilot = Pilot(port)
    try:
        term.wait_for(rf"waiting for a heartbeat on udpin:127\.0\.0\.1:{port}", 60)
        pilot.wait_for_station(timeout=30)
        ds = list(decisions(6, seed=3))
        pilot.explain(ds)
        d = ds[3]
        other = ACTIONS[(d.action + 1) % 4]
        term.type(f"why {d.step} {other[:3]}")
        # (generous waits: the view redraws on a shared, loaded machine in the full suite)
        term.wait_for(rf"ask> why {d.step} {other[:3]}_", 60)  # the line being typed is part of the view
        term.type(other[3:], enter=True)
        term.wait_for(rf"\? why {d.step} {other}: Step {d.step}, why not {other}\? ", 60)
        term.type("why 99 left", enter=True)
        term.wait_for(r"\? why 99 left: no decision at step 99 in this session", 60)
        pilot.explain(list(decisions(8, seed=3))[6:])  # the view redrawn after the questions
        # one view on the screen, none scrolled into the history: no repeated borders, no echoed questions
        shown = term.screen(history=True)
        assert shown.count(TITLE) == 1, shown
        assert "why 99 left\n" not in shown
    finally:
        pilot.close()
        term.type("\x03")  # Ctrl-C, as a user ends it
    try:
        term.wait_for(r"EXIT=0", 30)
        after = term.screen(history=True)
        assert re.search(r"(?<!-)\becho\b", after) and re.search(r"(?<!-)\bicanon\b", after), after  # given back
        assert after.count(TITLE) == 1  # the last view, printed once on the normal screen
    finally:
        term.close()


@pytest.mark.slow
def test_a_question_typed_into_a_mission_console_is_answered(tmp_path):
    (tmp_path / "m.toml").write_text(f"""
[mission]
name = "console"
task = "episodic"
seed = 2
model = "{MODEL}"
speedup = 4
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[35.5, 35.5]]
[flight]
start = [5, 5]
[run]
step_budget = 16
""")
    out = tmp_path / "out"
    term = Terminal(f"{shlex.quote(sys.executable)} -m xdrone.cli mission {shlex.quote(str(tmp_path / 'm.toml'))} "
                    f"--out {shlex.quote(str(out))} --console")
    try:
        moved = term.wait_for(r"Step 2: I moved (\w+)", 180).group(1)
        other = ACTIONS[(ACTIONS.index(moved) + 1) % 4]
        term.type(f"why 2 {other}", enter=True)
        answer = term.wait_for(rf"\? why 2 {other}: (Step 2, why not {other}\? .+?\.) ", 60).group(1)
        term.wait_for(r"EXIT=0", 240)
        after = term.screen(history=True)
        assert re.search(r"(?<!-)\becho\b", after), after  # the terminal's echo is back on
    finally:
        term.close()
    why = subprocess.run([sys.executable, "-m", "xdrone.cli", "why", "--log", str(out / "session.tlog"), "--step", "2",
                          "--instead", other], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert why.returncode == 0, why.stderr
    assert answer == why.stdout.strip()
