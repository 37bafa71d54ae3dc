"""The review of a real ArduCopter telemetry log (no agent decisions): a quadcopter's modes, battery and path.

The log is two flights of a quadcopter recorded by a ground station in 2015 (tests/data/arducopter-flight-replay.md:
from DroneKit-Python's examples, Apache License 2.0).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from cli_support import run_in_process
from introspection.replay import TIMESTAMP_BYTES, iter_log
from test_review_browser import COUNT_JS, browser, needs_chromium, offline  # noqa: F401 (browser: a fixture)
from xdrone.review import write_review
from xdrone.review.data import read_review

DATA = Path(__file__).parent / "data" / "arducopter-flight-replay.tlog"
READY = "window.Bokeh !== undefined && Bokeh.documents.length > 0 && document.readyState === 'complete'"
KML = "{http://www.opengis.net/kml/2.2}"


def test_a_copter_log_gets_its_modes_arming_battery_and_path():
    r = read_review(DATA)
    assert r.steps == [] and r.flights == [] and r.vehicle == (1, 1) and r.vehicle_kind == "ARDUPILOTMEGA QUADROTOR"
    order = [ev.text for ev in r.events if ev.kind == "mode"]
    assert order == ["mode STABILIZE", "disarmed", "armed", "mode LOITER", "mode STABILIZE", "disarmed", "armed",
                     "mode RTL", "mode STABILIZE", "disarmed"]
    assert ("failsafe", "Low Battery!") in {(ev.kind, ev.text) for ev in r.events}
    msgs = [m for m in iter_log(DATA) if m.get_type() != "BAD_DATA" and m.get_srcSystem() == 1]
    gpi = [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT" and (m.lat or m.lon)]
    assert len(r.series["alt"].t) == len(gpi) == len(r.track) > 700 and max(r.series["alt"].v) > 12
    battery = r.series["battery"].v
    assert r.battery_unit == "%" and battery[0] == 99 and battery[-1] < 60  # the copter's own charge estimate
    assert 289 < r.duration_s < 291


def test_a_copter_without_an_airspeed_sensor_says_its_wind_is_no_measurement():
    hud = [m for m in iter_log(DATA) if m.get_type() == "VFR_HUD" and m.get_srcSystem() == 1]
    assert len(hud) > 700 and all(m.airspeed == m.groundspeed for m in hud)  # ArduCopter sends groundspeed as airspeed
    assert any(m.groundspeed > 5 for m in hud)
    r = read_review(DATA)
    assert set(r.series["wind"].v) == {0.0} and "calm air, or no airspeed sensor" in r.wind_source


def test_packets_of_an_older_message_definition_are_not_called_damage(tmp_path):
    r = read_review(DATA)
    bad = [m for m in iter_log(DATA) if m.get_type() == "BAD_DATA"]
    assert {m.reason.split(" 0x")[0] for m in bad} == {"invalid MAVLink CRC in msgID 142"}
    assert r.mismatched == {142: len(bad)} == {142: 283}
    assert r.replay.bad_bytes == sum(TIMESTAMP_BYTES + len(m.data) for m in bad)
    html = write_review(DATA, tmp_path / "p.html").read_text()
    assert f"Unread messages: skipped {r.replay.bad_bytes} of {r.replay.size} bytes, 283 packets of message id " \
           "142: whole packets whose checksum fails" in html and "Damaged log" not in html
    # the same log with noise over its middle is damaged, and says so
    raw = bytearray(DATA.read_bytes())
    raw[len(raw) // 2:len(raw) // 2 + 3000] = bytes((k * 37 + 11) % 256 for k in range(3000))
    (tmp_path / "d.tlog").write_bytes(bytes(raw))
    assert read_review(tmp_path / "d.tlog").mismatched == {}
    assert "Damaged log: skipped" in write_review(tmp_path / "d.tlog", tmp_path / "d.html").read_text()


def test_the_cli_writes_the_page_and_the_kml_of_the_flights(tmp_path):
    res = run_in_process("review", str(DATA), "--out", str(tmp_path / "p.html"), "--kml", str(tmp_path / "p.kml"))
    assert res.returncode == 0, res.stderr
    assert "no agent decisions (telemetry only)" in res.stderr
    assert "packets this reader defines otherwise (283 of message id 142)" in res.stderr and "bad bytes" not in res.stderr
    assert "This log holds no agent decisions" in (tmp_path / "p.html").read_text()
    line = ET.parse(tmp_path / "p.kml").getroot().find(f".//{KML}LineString/{KML}coordinates")
    points = [tuple(map(float, p.split(","))) for p in line.text.split()]
    track = read_review(DATA).track
    assert len(points) == len(track) and points[-1] == (track[-1][2], track[-1][1], track[-1][3])
    assert all(-35.37 < lat < -35.36 and 149.16 < lon < 149.17 for lon, lat, _ in points)


@needs_chromium
def test_the_copter_page_renders_in_chromium(browser, tmp_path):
    page = write_review(DATA, tmp_path / "c.html")
    browser.open(page, READY)
    assert "holds no agent decisions" in browser.wait_text("no-decisions")
    assert "Unread messages: skipped" in browser.wait_text("damage")
    log = browser.wait_text("log")
    assert "Low Battery!" in log and "mode RTL" in log  # the vehicle's texts and modes in the log panel
    # the square and the four timelines (events, altitude, battery, wind) drawn: one canvas each
    assert browser.wait_for(COUNT_JS % '"canvas"') >= 5
    browser.screenshot(tmp_path / "copter.png")
    assert (tmp_path / "copter.png").stat().st_size > 30_000
    assert browser.errors() == [] and offline(browser.requests()) == []
