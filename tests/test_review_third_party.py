"""The review of another vehicle's log (no agent decisions) and of a damaged one: telemetry, and what was skipped.

The log is a real ArduPilot flight recorded by someone else (tests/data/README.md: ArduSub, MIT licence).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from cli_support import run_in_process
from introspection.replay import iter_log
from test_review_browser import COUNT_JS, browser, needs_chromium, offline  # noqa: F401 (browser: a fixture)
from xdrone.review import write_review
from xdrone.review.data import read_review

DATA = Path(__file__).parent / "data" / "ardusub-small-telemetry.tlog"
READY = "window.Bokeh !== undefined && Bokeh.documents.length > 0 && document.readyState === 'complete'"
KML = "{http://www.opengis.net/kml/2.2}"
COUNT_JS_CANVASES = COUNT_JS % '"canvas"'


def damaged_copy(tmp_path: Path) -> Path:
    """The log with 3000 bytes of noise over its middle and its last packet cut in half."""
    raw = bytearray(DATA.read_bytes())
    mid = len(raw) // 2
    raw[mid:mid + 3000] = bytes((k * 37 + 11) % 256 for k in range(3000))
    out = tmp_path / "damaged.tlog"
    out.write_bytes(bytes(raw[:-20]))
    return out


def test_a_log_without_decisions_gets_its_telemetry():
    r = read_review(DATA)
    assert r.steps == [] and r.flights == [] and r.vehicle == (1, 1) and "SUBMARINE" in r.vehicle_kind
    msgs = list(iter_log(DATA))
    first = next(k for k, m in enumerate(msgs) if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1)
    # every position with a fix from the autopilot, once its first heartbeat told which system it is
    gpi = sum(m.get_type() == "GLOBAL_POSITION_INT" and bool(m.lat or m.lon) for m in msgs[first:])
    assert len(r.series["alt"].t) == gpi == len(r.track) and len(r.series["north"].t) > 700
    assert len(r.series["battery"].t) > 500 and r.battery_unit == "V"  # this vehicle sends no charge estimate
    kinds = {(ev.kind, ev.text) for ev in r.events}
    assert ("mode", "armed") in kinds and ("mode", "disarmed") in kinds and ("mode", "mode MANUAL") in kinds
    assert any(k == "text" and t.startswith("ArduSub V4.1.1") for k, t in kinds)
    assert 260 < r.duration_s < 265


def test_the_page_says_it_holds_no_decisions_and_the_kml_holds_the_path(tmp_path):
    res = run_in_process("review", str(DATA), "--out", str(tmp_path / "p.html"), "--kml", str(tmp_path / "p.kml"))
    assert res.returncode == 0, res.stderr
    assert "no agent decisions (telemetry only) from 8366 messages" in res.stderr
    html = (tmp_path / "p.html").read_text()
    assert "This log holds no agent decisions" in html and "Damaged log" not in html
    assert "<script src=" not in html and "<link" not in html  # Bokeh's scripts are inlined
    line = ET.parse(tmp_path / "p.kml").getroot().find(f".//{KML}LineString/{KML}coordinates")
    points = [tuple(map(float, p.split(","))) for p in line.text.split()]
    track = read_review(DATA).track
    assert len(points) == len(track) and points[0] == (track[0][2], track[0][1], track[0][3])


def test_a_damaged_log_shows_what_could_be_read_and_says_how_much_was_skipped(tmp_path):
    log = damaged_copy(tmp_path)
    r = read_review(log)
    assert 3000 <= r.replay.bad_bytes < 4000 and r.replay.bad_packets > 0
    assert r.replay.messages > 8000 and len(r.series["alt"].t) > 700  # the rest was read
    page = write_review(log, tmp_path / "d.html")
    html = page.read_text()
    assert f"skipped {r.replay.bad_bytes} of {r.replay.size} bytes" in html


@needs_chromium
def test_the_telemetry_page_renders_in_chromium(browser, tmp_path):
    page = write_review(damaged_copy(tmp_path), tmp_path / "d.html")
    browser.open(page, READY)
    assert "holds no agent decisions" in browser.wait_text("no-decisions")
    assert "Damaged log: skipped" in browser.wait_text("damage")
    assert "ArduSub V4.1.1" in browser.wait_text("log")  # the vehicle's texts in the log panel
    # the square and the four timelines (events, altitude, battery, wind) drawn: one canvas each
    assert browser.wait_for(COUNT_JS_CANVASES) >= 5
    browser.screenshot(tmp_path / "telemetry.png")
    assert (tmp_path / "telemetry.png").stat().st_size > 30_000
    assert browser.errors() == [] and offline(browser.requests()) == []
