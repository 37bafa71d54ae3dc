"""The live ground station over real UDP sockets on 127.0.0.1, with a pymavlink pilot in the test."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from introspection.explainer import value_name
from introspection.normalize import HistoryNormalizer
from introspection.replay import replay_log
from introspection.station import Station
from introspection.tlog import TlogWriter
from protocol.decision import Decision
from protocol.mavlink import connect, mavlink
from protocol.statustext import TextIds, statustext_messages
from station_support import Pilot
from synthetic import decisions
from xdrone.scenario.processes import end_process, free_udp_port

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def station_thread(tmp_path):
    """A Station on a free port in a thread of this process; stopped and joined afterwards."""
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}")
    tlog = TlogWriter(tmp_path / "live.tlog")
    station = Station([conn], tlog, on_warning=lambda text: None)
    stop = threading.Event()
    thread = threading.Thread(target=station.run, args=(stop.is_set,), daemon=True)
    thread.start()
    pilot = Pilot(port)
    try:
        yield station, pilot, tmp_path / "live.tlog"
    finally:
        stop.set()
        thread.join(timeout=5)
        pilot.close()
        conn.close()
        tlog.close()
    assert not thread.is_alive()


def replay_once_logged(station, tlog, timeout: float = 5.0):
    """The replay of the live log once it holds every text the pilot heard.

    The station records a message just after sending it, so the pilot can hear an explanation's last text
    before the station's thread has written it to the log; replaying at once then raced that write.
    """
    end = time.monotonic() + timeout
    while True:
        station.tlog.flush()
        result = replay_log(tlog)
        if result.live_match() or time.monotonic() > end:
            return result
        time.sleep(0.01)


def test_station_explains_decisions_over_udp(station_thread):
    station, pilot, _ = station_thread
    pilot.wait_for_station()
    ds = list(decisions(12, seed=7))
    pilot.explain(ds)
    texts = [m for m in pilot.received if m.get_type() == "STATUSTEXT"]
    assert all(m.severity == mavlink.MAV_SEVERITY_INFO for m in texts)
    assert all(m.get_msgbuf()[0] == 0xFD for m in pilot.received)  # MAVLink 2 frames
    assert all(m.get_srcComponent() == 190 for m in pilot.received)
    hb = next(m for m in pilot.received if m.get_type() == "HEARTBEAT")
    assert hb.type == mavlink.MAV_TYPE_GCS and hb.autopilot == mavlink.MAV_AUTOPILOT_INVALID

    # Independent computation of what the station must say.
    tracker = HistoryNormalizer(100.0)
    shorts, longs = pilot.whole[0::2], pilot.whole[1::2]
    for d, short, long in zip(ds, shorts, longs):
        wire = Decision.from_floats(d.to_floats())  # float32, as sent
        probs = tracker.observe(wire.state_key, wire.q)
        assert short.startswith(f"#{d.step} ") and len(short) <= 50
        assert long.startswith(f"Step {d.step}: I moved {('left', 'right', 'forward', 'backward')[d.action]}")
        assert f"{math.floor(probs[d.action] * 100 + 0.5)} %" in long
    # Consecutive texts differ (MAVProxy drops a repeat within 2 s).
    assert all(a != b for a, b in zip(pilot.whole, pilot.whole[1:]))

    # The short form goes out alone (id 0); each long text is chunked under one non-zero id,
    # chunk_seq 0..n, and its chunks are never interleaved with another text.
    assert [m.id for m in texts if m.id == 0 and len(m.text) <= 50] and len(texts) > 2 * len(ds)
    runs: list[int] = []
    for m in texts:
        if m.id:
            if not runs or runs[-1] != m.id:
                assert m.id not in runs, "chunks of a text interleaved with another"
                runs.append(m.id)
    assert len(runs) == len(ds)
    for text_id in runs:
        seqs = [m.chunk_seq for m in texts if m.id == text_id]
        assert seqs == list(range(len(seqs))) and len(seqs) >= 2

    # NAMED_VALUE_FLOAT per action with the probabilities.
    nvf = [m for m in pilot.received if m.get_type() == "NAMED_VALUE_FLOAT"]
    assert len(nvf) == 4 * len(ds)
    assert [m.name for m in nvf[:4]] == [value_name(i) for i in range(4)]
    assert all(len(m.name) <= 10 and 0.0 <= m.value <= 1.0 for m in nvf)
    assert station.decisions == len(ds)


def test_station_with_equal_q_values_and_a_bad_decision(station_thread):
    station, pilot, _ = station_thread
    pilot.wait_for_station()
    equal = Decision(step=1, action=2, q=(3.5, 3.5, 3.5, 3.5), r_max=100.0, x_cell=5, y_cell=5, distance_bin=9)
    pilot.explain([equal])
    short, long = pilot.whole[-2:]
    assert short == "#1 Forward 100% = left 100%"
    assert "the same success probability of 100 %" in long and "no move is preferred yet" in long
    nvf = [m.value for m in pilot.received if m.get_type() == "NAMED_VALUE_FLOAT"]
    assert nvf == [1.0] * 4
    # A decision with a NaN Q-value is refused; the station carries on.
    bad = mavlink.MAVLink_debug_float_array_message(0, b"xrl", 2, [1.0, 0, 100.0, 0, 2, 0, 0, float("nan")] + [0.0] * 50)
    pilot.conn.mav.send(bad)
    pilot.explain([Decision(step=3, action=0, q=(9.0, 1.0, 1.0, 1.0), r_max=100.0)])
    assert pilot.whole[-2] == "#3 Left 100% > right 0%"
    assert station.bad_decisions == 1 and station.decisions == 2


def test_live_tlog_replays_to_the_same_texts(station_thread):
    station, pilot, tlog_path = station_thread
    pilot.wait_for_station()
    pilot.explain(list(decisions(20, seed=8)))
    result = replay_once_logged(station, tlog_path)
    assert result.regenerated_texts() == pilot.whole
    assert result.live_match() is True


def test_the_pilots_end_of_search_is_the_stations_last_text(station_thread):
    """A pilot's "search ended at step N: why" (chunked, NOTICE) gets the station's closing text, live and in replay."""
    station, pilot, tlog_path = station_thread
    pilot.wait_for_station()
    ds = list(decisions(6, seed=9))
    pilot.explain(ds)
    end = "search ended at step 6: the battery failsafe is bringing the vehicle home"
    for msg in statustext_messages(end, TextIds(), mavlink.MAV_SEVERITY_NOTICE):
        pilot.conn.mav.send(msg)
    pilot.wait_texts(2 * len(ds) + 1)
    last = pilot.whole[-1]
    assert last.startswith("Search ended at step 6: the battery failsafe is bringing the vehicle home.")
    assert f"of {len(ds)} decisions" in last
    result = replay_once_logged(station, tlog_path)
    assert result.regenerated_texts() == pilot.whole and result.live_match() is True
    pilot.conn.mav.statustext_send(mavlink.MAV_SEVERITY_INFO, b"an ordinary text")  # no closing for others
    pilot.pump(0.3)
    assert pilot.whole[-1] == last


# -- the real CLI, as a separate process ---------------------------------------------------------

@pytest.fixture
def station_process(tmp_path):
    """`xdrone station` as a subprocess on a free port; terminated (SIGTERM) by its handle afterwards."""
    port = free_udp_port()
    tlog = tmp_path / "session.tlog"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "xdrone.cli", "station", "--connect", f"udpin:127.0.0.1:{port}",
                             "--no-console", "--tlog", str(tlog)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pilot = Pilot(port)
    try:
        yield proc, pilot, tlog
    finally:
        pilot.close()
        end_process(proc, 10, (signal.SIGTERM, signal.SIGKILL))
        proc.stdout.close()
        proc.stderr.close()


@pytest.mark.slow
def test_cli_station_live_and_cli_replay_identical(station_process, tmp_path):
    proc, pilot, tlog = station_process
    pilot.wait_for_station(timeout=30)
    pilot.explain(list(decisions(25, seed=9)), timeout=10)
    proc.terminate()  # SIGTERM: the station closes its log cleanly and exits 0
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    printed = out.splitlines()
    assert printed[-1] == f"station: tlog {tlog}"
    assert printed[:-1] == pilot.whole[1::2]  # the long texts, as printed headless
    replay = subprocess.run([sys.executable, "-m", "xdrone.cli", "replay", str(tlog), "--json", str(tmp_path / "r.json")],
                            cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True,
                            timeout=60)
    assert replay.returncode == 0, replay.stderr
    assert replay.stdout.splitlines() == pilot.whole[1::2]
    assert "identical to the 50 live station texts" in replay.stderr
    short = subprocess.run([sys.executable, "-m", "xdrone.cli", "replay", str(tlog), "--short"], cwd=ROOT,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True, timeout=60)
    assert short.stdout.splitlines() == pilot.whole[0::2]


@pytest.mark.slow
def test_cli_station_bad_arguments_exit_2(tmp_path):
    for args in (["--connect", "bogus:thing"], ["--duration", "-1"], ["--max-decisions", "0"]):
        run = subprocess.run([sys.executable, "-m", "xdrone.cli", "station", "--no-console", "--tlog",
                              str(tmp_path / "x.tlog"), *args], cwd=ROOT, capture_output=True, text=True, timeout=60,
                             env=dict(os.environ, PYTHONPATH=str(ROOT)))
        assert run.returncode == 2, args
        assert len(run.stderr.strip().splitlines()) == 1 and "error" in run.stderr


@pytest.mark.slow
def test_cli_station_stops_after_max_decisions(tmp_path):
    port = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "xdrone.cli", "station", "--connect", f"udpin:127.0.0.1:{port}",
                             "--no-console", "--max-decisions", "3", "--tlog", str(tmp_path / "s.tlog")], cwd=ROOT,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    pilot = Pilot(port)
    try:
        pilot.wait_for_station(timeout=30)
        pilot.explain(list(decisions(3, seed=1)))
        out, err = proc.communicate(timeout=20)
        assert proc.returncode == 0 and "explained 3 decisions" in err
    finally:
        pilot.close()
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)


def test_station_reads_a_log_file_as_its_connection(tmp_path):
    """`--connect FILE`: the station explains a recorded log and stops at its end, writing nothing into it."""
    from synthetic import write_log

    src = write_log(tmp_path / "in.tlog", 8, seed=2)
    before = src.read_bytes()
    conn = connect(str(src))
    seen = []
    with TlogWriter(tmp_path / "out.tlog") as tlog:
        station = Station([conn], tlog, on_explanation=seen.append)
        deadline = time.monotonic() + 30
        assert station.run(lambda: time.monotonic() > deadline) == "eof"
    conn.close()
    assert len(seen) == 8 and src.read_bytes() == before
    result = replay_log(tmp_path / "out.tlog")
    assert result.live_match() is True and len(result.explanations) == 8


def test_a_failing_handler_does_not_stop_the_station(tmp_path):
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}")
    warnings: list[str] = []

    def broken_view(msg):
        raise RuntimeError("view bug")

    station = Station([conn], None, on_message=broken_view, on_warning=warnings.append)
    stop = threading.Event()
    thread = threading.Thread(target=station.run, args=(stop.is_set,), daemon=True)
    thread.start()
    pilot = Pilot(port)
    try:
        pilot.wait_for_station()
        pilot.explain(list(decisions(3, seed=4)))
    finally:
        stop.set()
        thread.join(timeout=5)
        pilot.close()
        conn.close()
    assert station.decisions == 3 and len(pilot.whole) == 6
    assert warnings and "view bug" in warnings[0]


def test_a_duplicated_decision_datagram_is_explained_once(station_thread):
    """A link that duplicates (xdrone relay --duplicate) delivers a decision twice: one explanation, in the replay too."""
    station, pilot, tlog = station_thread
    pilot.wait_for_station()
    ds = list(decisions(3, seed=11))
    ds[0].send(pilot.conn)
    ds[0].send(pilot.conn)  # the same bytes again, as a duplicating link delivers them
    pilot.wait_texts(2)  # its explanation in first: explain() counts the texts from where they stand
    pilot.explain(ds[1:])
    pilot.pump(0.3)  # anything a second explanation of ds[0] would have sent
    assert len(pilot.whole) == 2 * len(ds) and pilot.whole[0].startswith(f"#{ds[0].step} ")
    assert [t.split(" ")[0] for t in pilot.whole[0::2]] == [f"#{d.step}" for d in ds]
    assert station.decisions == len(ds) and station.seen.repeats == 1
    # the same payload at another time is another decision (a repeated state), not a repeat
    other = Decision.from_floats(ds[2].to_floats(), ds[2].time_usec + 1)
    start = len(pilot.whole)
    other.send(pilot.conn)
    pilot.wait_texts(start + 2)
    assert station.decisions == len(ds) + 1 and station.seen.repeats == 1
    result = replay_once_logged(station, tlog)
    assert len(result.explanations) == len(ds) + 1 and result.duplicate_decisions == 1
    assert result.live_match()
