"""`xdrone review` on bad input: one line on stderr, exit 2, no traceback, no page half-written."""

from __future__ import annotations

from pathlib import Path

import pytest

from cli_support import one_line_error, run_in_process
from introspection.tlog import TlogWriter
from protocol.mavlink import mavlink
from xdrone.review import write_review

DATA = Path(__file__).parent / "data" / "ardusub-small-telemetry.tlog"


def review(*args) -> object:
    return run_in_process("review", *map(str, args))


def test_a_missing_log(tmp_path):
    one_line_error(review(tmp_path / "none.tlog", "--out", tmp_path / "p.html"), "no such log file")
    assert not (tmp_path / "p.html").exists()


def test_a_folder_instead_of_a_log(tmp_path):
    one_line_error(review(tmp_path, "--out", tmp_path / "p.html"), "is a folder", "give a .tlog file")


def test_an_empty_log(tmp_path):
    (tmp_path / "e.tlog").write_bytes(b"")
    one_line_error(review(tmp_path / "e.tlog", "--out", tmp_path / "p.html"), "the log is empty")


def test_random_bytes_are_no_log(tmp_path):
    import random

    rnd = random.Random(3)
    (tmp_path / "r.tlog").write_bytes(bytes(rnd.randrange(256) for _ in range(20_000)))
    err = one_line_error(review(tmp_path / "r.tlog", "--out", tmp_path / "p.html"), "not a telemetry log")
    assert "bytes read as MAVLink" in err and not (tmp_path / "p.html").exists()
    with pytest.raises(ValueError, match="not a telemetry log"):
        write_review(tmp_path / "r.tlog", tmp_path / "p.html")


def test_out_is_a_folder(tmp_path):
    one_line_error(review(DATA, "--out", tmp_path), "is a folder", "review.html")


def test_out_cannot_be_written(tmp_path):
    (tmp_path / "file").write_text("x")
    one_line_error(review(DATA, "--out", tmp_path / "file" / "p.html"), "cannot write")


def test_the_out_option_is_required(tmp_path):
    one_line_error(review(DATA), "--out")


def test_kml_of_a_log_without_positions(tmp_path):
    log = tmp_path / "hb.tlog"
    with TlogWriter(log) as w:
        for k in range(20):
            hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                   0, 0, mavlink.MAV_STATE_STANDBY, 3)
            hb.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
            w.write(hb, 1000.0 + k)
    one_line_error(review(log, "--out", tmp_path / "p.html", "--kml", tmp_path / "p.kml"), "no GPS positions")
    assert not (tmp_path / "p.kml").exists()
    res = review(log, "--out", tmp_path / "p.html")  # the page alone: telemetry only, which is heartbeats
    assert res.returncode == 0, res.stderr
    assert "no agent decisions" in res.stderr and "holds no agent decisions" in (tmp_path / "p.html").read_text()


def test_a_garbled_decision_is_reported_not_fatal(tmp_path):
    log = tmp_path / "nan.tlog"
    mav = mavlink.MAVLink(None, srcSystem=253, srcComponent=191)
    with TlogWriter(log) as w:
        for k in range(12):
            hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                   0, 0, mavlink.MAV_STATE_STANDBY, 3)
            hb.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
            w.write(hb, 1000.0 + k)
        for name in (b"xrl", b"xrl+"):  # a decision and a companion whose every float is NaN
            bad = mavlink.MAVLink_debug_float_array_message(0, name, 3, [float("nan")] * 58)
            bad.pack(mav)
            w.write(bad, 1013.0)
    res = review(log, "--out", tmp_path / "p.html")
    assert res.returncode == 0, res.stderr
    html = (tmp_path / "p.html").read_text()
    assert "holds no agent decisions" in html and "1 decision lost or unreadable" in html
