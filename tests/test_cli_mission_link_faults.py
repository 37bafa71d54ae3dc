"""Missions through link faults (a relay on every link), and what the report counts.

The full campaign (20 seeds, loss 0-30 %) is bench/faults_links.py; here a few seeded missions at
20 % loss and 100 ms +- 20 ms, and fast tests of the accounting the report does.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path
from types import SimpleNamespace

import pytest

from mavclient.write_behind import MAX_DATAGRAM
from protocol.mavlink import connect, mavlink
from xdrone.scenario import gps_dropout
from xdrone.scenario.gps_dropout import GpsDropout
from xdrone.scenario.link_report import check_moves, commanded_targets, decision_accounting
from xdrone.scenario.processes import XDRONE, free_udp_port

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"


def step(n: int, north: float, east: float, action: int = 0, refused: bool = False, episode: int = 0) -> dict:
    return {"step": n, "episode": episode, "action": action, "north": north, "east": east, "refused": refused}


# actions: 0 left (-east), 1 right (+east), 2 forward (+north), 3 backward (-north) -- protocol/actions.py
FLOWN = [step(1, 10.52, 12.49, 2), step(2, 10.47, 13.55, 1), step(3, 10.5, 13.5, 1, refused=True),
         step(4, 11.5, 13.51, 2)]


def test_commanded_targets_start_cell_then_each_accepted_move():
    assert commanded_targets(FLOWN) == [(9.5, 12.5), (10.5, 12.5), (10.5, 13.5), (11.5, 13.5)]


def change(n: float, e: float, t: float = 0.0):
    return SimpleNamespace(time_s=t, north=n, east=e)


def test_a_stale_target_after_the_next_one_is_a_move_executed_twice():
    commanded = commanded_targets(FLOWN)
    takeoff = change(20.0, 20.0)
    clean = check_moves(commanded, [takeoff] + [change(*t) for t in commanded])
    assert clean.as_dict()["moves_executed_twice"] == 0 and clean.unexpected == [] and clean.missing == 0
    # the resend of (10.5, 12.5) overtaken by the next target: the vehicle flies back to it
    stale = [takeoff, change(9.5, 12.5), change(10.5, 12.5), change(10.5, 13.5), change(10.5, 12.5, 7.0),
             change(11.5, 13.5)]
    twice = check_moves(commanded, stale)
    assert len(twice.executed_twice) == 1 and twice.executed_twice[0]["time_s"] == 7.0 and twice.missing == 0
    odd = check_moves(commanded, stale[:4] + [change(30.5, 1.5)] + stale[5:])
    assert len(odd.unexpected) == 1 and not odd.executed_twice
    # a setpoint the onboard view did not sample is missing, not a double move
    skipped = check_moves(commanded, [takeoff] + [change(*t) for t in commanded if t != (10.5, 13.5)])
    assert skipped.missing == 1 and not skipped.executed_twice and not skipped.unexpected


def test_every_flown_decision_is_in_the_tlog_or_lost():
    flown = [{"step": k} for k in range(1, 11)]
    acc = decision_accounting(flown, [0, 1, 1, 3, 4, 5, 9], vehicle_steps={0, 1, 2, 3, 4, 5, 9})
    assert acc["flown"] == 10 and acc["in_tlog"] == 6 and acc["lost"] == 4 and acc["lost_steps"] == [2, 6, 7, 8]
    assert acc["lost_before_vehicle"] == 3 and acc["lost_after_vehicle"] == 1 and acc["duplicated_in_tlog"] == 1
    assert acc["accounted"]
    assert not decision_accounting(flown, [0, 42], None)["accounted"]  # a decision nobody flew: not accounted


def test_gps_dropout_reports_a_vehicle_without_the_parameter():
    d = GpsDropout(after_s=2.0, duration_s=1.0)
    pos = mavlink.MAVLink_global_position_int_message(10_000, 0, 0, 0, 1500, 0, 0, 0, 0)
    d.on_message(pos)
    assert d.record.takeoff_s == 10.0
    sink = connect(f"udpout:127.0.0.1:{free_udp_port()}", 251, 190)  # nobody listens: the sets go nowhere
    try:
        d.tick(sink.mav)
        assert d._want is None  # not yet: 2 s after take-off
        d.on_message(mavlink.MAVLink_global_position_int_message(12_500, 0, 0, 0, 5000, 0, 0, 0, 0))
        d.tick(sink.mav)
        assert d._want == 1.0 and d._sends == 1
        d.on_message(mavlink.MAVLink_statustext_message(4, b"Param: unknown parameter 'SIM_GPS_DISABLE'"))
        r = d.finish()
        assert not r.done and "no parameter SIM_GPS_DISABLE" in r.error and "unknown parameter" in r.error
    finally:
        sink.close()


def test_gps_dropout_gives_up_on_a_silent_vehicle(monkeypatch):
    monkeypatch.setattr(gps_dropout, "RESEND_S", 0.0)
    d = GpsDropout(after_s=0.0, duration_s=1.0)
    d.on_message(mavlink.MAVLink_global_position_int_message(1000, 0, 0, 0, 2000, 0, 0, 0, 0))
    sink = connect(f"udpout:127.0.0.1:{free_udp_port()}", 251, 190)
    try:
        for _ in range(gps_dropout.ATTEMPTS + 1):
            d.tick(sink.mav)
        assert d._sends == gps_dropout.ATTEMPTS and "did not acknowledge SIM_GPS_DISABLE = 1" in d.finish().error
    finally:
        sink.close()
    early = GpsDropout(after_s=50.0, duration_s=1.0)
    assert "no take-off" in early.finish().error


def mission(tmp_path: Path, name: str, tables: str) -> tuple[subprocess.CompletedProcess, dict]:
    """A short episodic search (about 6 moves) with the given extra tables."""
    path = tmp_path / f"{name}.toml"
    path.write_text(f"""
[mission]
name = "{name}"
seed = 1
model = "{MODEL}"
timeout_s = 150
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[21.5, 20.5]]
[flight]
start = [18, 17]
{tables}
""")
    out = tmp_path / f"out-{name}"
    res = subprocess.run([*XDRONE, "mission", str(path), "--out", str(out), "--no-review"], capture_output=True, text=True,
                         timeout=240)
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
    return res, report


def lossy(seed: int, extra: str = "") -> str:
    """20 % loss and 100 ms +- 20 ms on every link, the fault pattern of `seed`."""
    return f'[faults]\nloss = 20\nlatency = "100ms"\njitter = "20ms"\nseed = {seed}\n{extra}\n'


def assert_survived(res: subprocess.CompletedProcess, report: dict) -> None:
    assert res.returncode == 0 and report.get("passed"), res.stdout[-3000:] + res.stderr[-2000:]
    assert report["finds"] == 1
    d = report["decisions"]
    assert d["accounted"] and d["in_tlog"] + d["lost"] == d["flown"] == report["steps"]
    assert report["lost_decisions"] == d["lost"]
    assert (f"[PASS] every decision in the tlog or counted as lost: yes, got flown {d['flown']}, "
            f"in tlog {d['in_tlog']}, lost {d['lost']}") in res.stdout
    m = report["moves"]
    assert m["moves_executed_twice"] == 0 and m["unexpected_targets"] == 0
    assert m["setpoint_changes"] >= m["commanded_targets"] > report["steps"] - 1  # the onboard view saw the moves
    for name in ("pilot", "station", "monitor"):  # the faults were really there, on every link
        assert sum(c["dropped"] for c in report["links"][name]["directions"].values()) > 0, name


# One seeded mission at 20 % / 100 ms in the suite (about 25 s), with duplicates, reordering and corruption too,
# and every link signed (the two were separate missions, 25 s each); bench/faults_links.py flies 20 seeds per loss.
@pytest.mark.slow
def test_a_signed_mission_survives_every_fault_at_once(tmp_path):
    # 1 % corruption, not 0.1 %: in lockstep the pilot's link carries about 2000 datagrams a way, so
    # 0.1 % expected two hits and sometimes drew none (a test of nothing).
    res, report = mission(tmp_path, "every-fault", lossy(2, "duplicate = 1\nreorder = 1\ncorrupt = 1")
                          + '[signing]\npassphrase = "mission-key"\n')
    assert_survived(res, report)
    dirs = report["links"]["pilot"]["directions"].values()
    for kind in ("duplicated", "reordered", "corrupted"):
        assert sum(d[kind] for d in dirs) > 0, kind
    # The vehicle signed and counted no unsigned message: every link signed with the one key (the monitor and the
    # onboard view too). What it rejected the relay made: a corruption in the 13 signature bytes (the CRC does not
    # cover them) is a bad signature, and every message of a datagram duplicated or reordered towards it is a replay
    # (timestamps grow; a datagram holds up to MAX_DATAGRAM bytes of messages, 26 bytes the smallest signed one).
    vehicle = (tmp_path / "out-every-fault" / "vehicle.log").read_text()
    counts = re.search(r"signing rejected (\d+) unsigned, (\d+) bad signature, (\d+) replayed", vehicle)
    assert "MAVLink 2 signing" in vehicle and counts and counts[1] == "0", vehicle[-1500:]
    towards = {kind: sum(link["directions"]["forward"][kind] for link in report["links"].values())
               for kind in ("corrupted", "duplicated", "reordered")}
    most = MAX_DATAGRAM // 26
    assert int(counts[2]) <= towards["corrupted"]
    assert int(counts[3]) <= most * (towards["duplicated"] + towards["reordered"])
    station = (tmp_path / "out-every-fault" / "station.log").read_text()
    assert "rejected 0 unsigned" in station, station[-1500:]


LAG_S = 4.0
"""Simulated seconds a wall-clock injection may lag at --speedup max (xdrone/scenario/gps_dropout.py): about 20 ms of
wall time at 200x."""


@pytest.mark.slow
def test_the_monitor_switches_the_gps_off_and_on(tmp_path):
    res, report = mission(tmp_path, "gps", "[faults]\ngps_dropout = [2, 2]\n")
    assert res.returncode == 0 and report["passed"], res.stdout[-3000:]
    g = report["gps_dropout"]
    # The echo's time lags the change by the clock's 2 Hz samples, the vehicle's servicing of its links (at most
    # once a wall millisecond while a grant runs) and the monitor's own wall-clock delay, all of it times the
    # mission's speed: a mission at 100-200x real time turns 10 ms of a busy machine's scheduling into 1-2 s.
    assert g["done"] and g["takeoff_s"] + 2 <= g["off_at_s"] <= g["takeoff_s"] + 2 + LAG_S
    assert g["off_at_s"] + 2 <= g["on_at_s"] <= g["off_at_s"] + 2 + LAG_S
    assert "[PASS] gps dropout injected" in res.stdout
