"""Ask the station why from any ground station: a COMMAND_LONG (MAV_CMD_USER_2, param1 = step, param2 = move
index) to its component is answered as STATUSTEXT and COMMAND_ACK, with the counterfactual `xdrone why` gives."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from introspection.questions import ASK_WHY_COMMAND, Questions
from protocol.actions import ACTIONS
from protocol.mavlink import mavlink
from station_support import Pilot
from synthetic import decisions
from xdrone.scenario.processes import end_process, free_udp_port

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))


def ask(pilot: Pilot, step: float, move: float, target=(252, 190), timeout: float = 10.0):
    """Send the question; return (the COMMAND_ACK, the whole texts the station said meanwhile)."""
    before_texts, before_msgs = len(pilot.whole), len(pilot.received)
    pilot.conn.mav.command_long_send(target[0], target[1], ASK_WHY_COMMAND, 0, step, move, 0, 0, 0, 0, 0)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        pilot.pump(0.05)
        acks = [m for m in pilot.received[before_msgs:] if m.get_type() == "COMMAND_ACK"]
        if acks:
            return acks[0], pilot.whole[before_texts:]
    raise AssertionError(f"no COMMAND_ACK within {timeout} s")


def xdrone_why(tlog: Path, step: int, move: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "xdrone.cli", "why", "--log", str(tlog), "--step", str(step),
                           "--instead", move], cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60)


@pytest.fixture
def station(tmp_path):
    """`xdrone station` (headless) on a free port, and a pymavlink pilot beside it."""
    port = free_udp_port()
    tlog = tmp_path / "session.tlog"
    proc = subprocess.Popen([sys.executable, "-m", "xdrone.cli", "station", "--connect", f"udpin:127.0.0.1:{port}",
                             "--no-console", "--tlog", str(tlog)], cwd=ROOT, env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    pilot = Pilot(port)
    try:
        yield proc, pilot, tlog
    finally:
        pilot.close()
        end_process(proc, 10, (signal.SIGTERM, signal.SIGKILL))
        proc.stderr.close()


def test_pymavlink_asks_and_gets_the_counterfactual_and_an_ack(station):
    proc, pilot, tlog = station
    pilot.wait_for_station(timeout=30)
    ds = list(decisions(8, seed=4))
    pilot.explain(ds)
    d = ds[5]
    other = (d.action + 1) % len(ACTIONS)
    ack, texts = ask(pilot, d.step, other)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == (253, 191)  # to whoever asked
    assert len(texts) == 1 and texts[0].startswith(f"Step {d.step}, why not {ACTIONS[other]}? ")
    # -1 asks about the latest decision
    ack, latest = ask(pilot, -1, (ds[-1].action + 1) % 4)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED and latest[0].startswith(f"Step {ds[-1].step}, why not ")
    # DENIED, each with its reason
    ack, texts = ask(pilot, 999, 0)
    assert ack.result == mavlink.MAV_RESULT_DENIED and texts == ["why: no decision at step 999 in this session"]
    ack, texts = ask(pilot, d.step, 7)
    assert ack.result == mavlink.MAV_RESULT_DENIED and texts[0].startswith("why: param2 must be a move index (0 left")
    ack, texts = ask(pilot, d.step, d.action)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert texts == [f"why: at step {d.step} I did move {ACTIONS[d.action]}"]
    ack, texts = ask(pilot, 2.5, 0)
    assert ack.result == mavlink.MAV_RESULT_DENIED and texts[0].startswith("why: param1 must be a step number")
    # addressed to another component: not ours to answer (the vehicle's, say)
    before = len(pilot.received)
    pilot.conn.mav.command_long_send(252, 1, ASK_WHY_COMMAND, 0, d.step, other, 0, 0, 0, 0, 0)
    ask(pilot, d.step, other)  # a question that is answered, so everything sent before has arrived
    assert len([m for m in pilot.received[before:] if m.get_type() == "COMMAND_ACK"]) == 1
    proc.terminate()
    proc.wait(10)
    said = proc.stderr.read()
    # headless, the station says what it waits for and when the wait is over
    assert "waiting for a heartbeat on udpin:127.0.0.1:" in said
    # the very answer `xdrone why` gives from the station's log
    why = xdrone_why(tlog, d.step, ACTIONS[other])
    assert why.returncode == 0, why.stderr
    answer = [t for t in pilot.whole if t.startswith(f"Step {d.step}, why not {ACTIONS[other]}? ")]
    assert answer and all(a == why.stdout.strip() for a in answer)


def test_the_typed_console_question_and_the_command_share_one_answer():
    from introspection.explainer import Explainer
    q = Questions()
    explainer = Explainer()
    ds = list(decisions(4, seed=1))
    for d in ds:
        q.add(explainer.explain(d, (1, 191)))
    d = ds[2]
    other = (d.action + 2) % 4
    typed = q.answer_typed(f"why {d.step} {ACTIONS[other]}")
    assert q.ask(d.step, other) == (True, typed)
    assert q.answer_typed("why 99 left") == "no decision at step 99 in this session"
    assert q.answer_typed("hello there you").startswith("ask: why [STEP] ACTION")
