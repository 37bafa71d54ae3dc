"""Offline replay: explanations from a log, chunked texts, no-decision logs, damaged logs, `xdrone why`."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from introspection.explainer import Explainer
from introspection.replay import replay_log
from protocol.mavlink import mavlink
from synthetic import decisions, write_log
from xdrone.cli import main


def test_replay_explains_every_decision_in_order(tmp_path):
    log = write_log(tmp_path / "a.tlog", 60, telemetry_per_decision=4, seed=1)
    result = replay_log(log)
    assert result.bad_bytes == 0 and result.bad_packets == 0
    assert result.messages == 60 * 5
    explainer = Explainer()
    expected = [explainer.explain(d, (253, 191)) for d in decisions(60, seed=1)]
    assert [e.decision.step for e in result.explanations] == [e.decision.step for e in expected]
    # The log carries float32 Q-values; the probabilities agree to float32 precision.
    np.testing.assert_allclose([e.probabilities for e in result.explanations],
                               [e.probabilities for e in expected], atol=1e-4)
    assert sum(a.long == b.long for a, b in zip(result.explanations, expected)) >= 58
    assert result.live_match() is None  # no station texts in a pilot-only log


def test_replay_cli_text_csv_json(tmp_path, capsys):
    log = write_log(tmp_path / "a.tlog", 10, seed=2)
    rc = main(["replay", str(log), "--csv", str(tmp_path / "o.csv"), "--json", str(tmp_path / "o.json")])
    out, err = capsys.readouterr()
    assert rc == 0
    lines = out.splitlines()
    assert len(lines) == 10 and lines[0].startswith("Step 0: I moved ")
    assert "10 decisions from 70 messages" in err
    rows = (tmp_path / "o.csv").read_text().splitlines()
    assert len(rows) == 11 and rows[0].startswith("sysid,compid,time_usec,task")
    doc = json.loads((tmp_path / "o.json").read_text())
    assert doc["summary"]["decisions"] == 10 and doc["summary"]["bad_bytes"] == 0
    assert [d["long"] for d in doc["decisions"]] == lines
    assert main(["replay", str(log), "--short"]) == 0
    short = capsys.readouterr().out.splitlines()
    assert short[0].startswith("#0 ") and all(len(s) <= 50 for s in short)


def _vehicle_only_log(path, n=20):
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with open(path, "wb") as f:
        for i in range(n):
            msg = vehicle.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3)
            f.write(struct.pack(">Q", 1_700_000_000_000_000 + i * 1000) + msg.pack(vehicle))
    return path


def test_log_without_decisions_is_one_line_and_exit_2(tmp_path, capsys):
    log = _vehicle_only_log(tmp_path / "other.tlog")
    assert main(["replay", str(log)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1
    assert "no agent decisions" in err and "20 messages" in err
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    assert main(["replay", str(empty)]) == 2
    assert main(["replay", str(tmp_path / "missing.tlog")]) == 2
    assert "no such log file" in capsys.readouterr().err


def test_corrupted_and_truncated_log_is_read_past_the_bad_bytes(tmp_path, capsys):
    good = write_log(tmp_path / "good.tlog", 100, seed=3).read_bytes()
    bad = bytearray(good)
    middle = len(bad) // 2
    bad[middle:middle + 40] = bytes(b ^ 0xA5 for b in bad[middle:middle + 40])
    bad = bytes(bad[:-30])  # and a truncated last packet
    path = tmp_path / "bad.tlog"
    path.write_bytes(bad)
    clean, damaged = replay_log(tmp_path / "good.tlog"), replay_log(path)
    # Most decisions survive: at most the one or two packets hit by the damage are lost.
    assert 95 <= len(damaged.explanations) < 100
    assert damaged.explanations[-1].decision.step == clean.explanations[-2].decision.step or \
        damaged.explanations[-1].decision.step == clean.explanations[-1].decision.step
    assert damaged.bad_bytes >= 70 and damaged.bad_packets >= 1
    assert main(["replay", str(path)]) == 0
    err = capsys.readouterr().err
    assert f"skipped {damaged.bad_bytes} bad bytes" in err


def test_garbage_file_is_no_decisions_with_bad_bytes(tmp_path, capsys):
    path = tmp_path / "noise.tlog"
    path.write_bytes(bytes(range(256)) * 8)
    assert main(["replay", str(path)]) == 2
    err = capsys.readouterr().err
    assert "no agent decisions" in err and "bad bytes" in err


def test_all_equal_q_values(tmp_path):
    log = write_log(tmp_path / "eq.tlog", 5, equal_q=True)
    result = replay_log(log)
    for e in result.explanations:
        assert e.degenerate and len(set(e.probabilities)) == 1
        assert e.probabilities[0] == pytest.approx(1.0)
        assert "the same success probability" in e.long and "no move is preferred yet" in e.long
        assert " = " in e.short


def test_why_command(tmp_path, capsys):
    log = write_log(tmp_path / "a.tlog", 30, seed=4)
    result = replay_log(log)
    e = result.explanations[7]
    other = next(a for a in ("left", "right", "forward", "backward") if a != ("left", "right", "forward", "backward")[e.decision.action])
    step, episode = e.decision.step, e.decision.episode
    assert main(["why", "--log", str(log), "--step", str(step), "--episode", str(episode), "--instead", other]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"Step {step}, why not {other}? ")
    assert out.strip().rstrip(".").endswith(e.why_not(other)[1])
    chosen = ("left", "right", "forward", "backward")[e.decision.action]
    assert main(["why", "--log", str(log), "--step", str(step), "--episode", str(episode), "--instead", chosen]) == 2
    assert "did move" in capsys.readouterr().err
    assert main(["why", "--log", str(log), "--step", "999", "--instead", "left"]) == 2
    assert main(["why", "--log", str(log), "--step", "1", "--instead", "up"]) == 2
    assert "unknown action" in capsys.readouterr().err


def test_why_uses_the_history_up_to_that_step(tmp_path, capsys):
    """Probabilities are those at the time of the decision, not after the whole log."""
    log = write_log(tmp_path / "a.tlog", 50, seed=5)
    result = replay_log(log)
    first = result.explanations[0]
    # Re-explaining the first decision after the whole history would generally differ; `why` must not.
    assert main(["why", "--log", str(log), "--step", str(first.decision.step), "--episode",
                 str(first.decision.episode), "--instead",
                 "right" if first.decision.action != 1 else "left", "--short"]) == 0
    short = capsys.readouterr().out.strip()
    assert short == first.why_not("right" if first.decision.action != 1 else "left")[0]


def test_log_names_do_not_change_how_it_is_read(tmp_path):
    """A .bin name or a /bin/ folder must not make pymavlink read a DataFlash log or execute the file."""
    (tmp_path / "bin").mkdir()
    for name in ("bin/flight.tlog", "flight.bin", "flight.log"):
        log = write_log(tmp_path / name, 5, seed=6)
        log.chmod(0o755)
        assert len(replay_log(log).explanations) == 5


def test_replay_reports_where_live_texts_differ(tmp_path, capsys):
    """A log holding a station's texts for decisions it does not hold: the difference is reported, exit 1."""
    full = write_log(tmp_path / "full.tlog", 12, seed=9, with_station=True).read_bytes()
    result = replay_log(tmp_path / "full.tlog")
    assert result.live_match() is True and result.first_difference() is None
    # Drop the first decision's packet: the replay's history and step sequence change.
    data = bytearray(full)
    from introspection.replay import iter_log
    offset = 0
    for msg in iter_log(tmp_path / "full.tlog"):
        size = 8 + len(msg.get_msgbuf())
        if msg.get_type() == "DEBUG_FLOAT_ARRAY":
            del data[offset:offset + size]
            break
        offset += size
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(bytes(data))
    damaged = replay_log(cut)
    assert damaged.live_match() is False and damaged.first_difference() == 0
    assert main(["replay", str(cut)]) == 1
    assert "DIFFERENT from the live station texts in the log from text 0 on" in capsys.readouterr().err
