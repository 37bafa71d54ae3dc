"""The review of a real flight: both demo missions flown through the whole stack, their pages opened in Chromium.

Each mission (vehicle, station and pilot as processes over UDP) writes session.tlog; the review is checked
against what the mission itself recorded (report.json, flight.json, the live station's decisions.csv).
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from cli_support import run_in_process
from protocol.actions import MOVES
from test_review_browser import COUNT_JS, browser, needs_chromium, offline  # noqa: F401 (browser: a fixture)
from xdrone.review.data import read_review

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
READY = "window.Bokeh !== undefined && Bokeh.documents.length > 0 && document.readyState === 'complete'"
SLIDER = "Bokeh.documents[0].get_model_by_name('step')"


@pytest.fixture(scope="module", params=["demo-episodic", "demo-non-episodic"])
def flown(request, tmp_path_factory):
    """A demo mission flown once per module: its output folder."""
    out = tmp_path_factory.mktemp(request.param) / "out"
    res = subprocess.run([sys.executable, "-m", "xdrone.cli", "mission", str(ROOT / "mission_files" /
                          f"{request.param}.toml"), "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    return out


def test_the_review_holds_what_the_mission_recorded(flown):
    r = read_review(flown / "session.tlog")
    report = json.loads((flown / "report.json").read_text())
    flight = json.loads((flown / "flight.json").read_text())
    with (flown / "decisions.csv").open() as f:
        live = list(csv.DictReader(f))
    # every decision, with the live station's own texts, in order
    assert len(r.steps) == report["steps"] == len(live)
    assert [s.e.long for s in r.steps] == [row["long"] for row in live]
    assert [s.e.short for s in r.steps] == [row["short"] for row in live]
    # the heat map is the posterior the station put in words
    assert all(s.belief_words == s.e.belief.words() for s in r.steps)
    assert all(abs(float(s.belief.sum()) - 1.0) < 1e-6 for s in r.steps)
    # finds where the flight found them, and the summary's counts
    finds = [ev for ev in r.events if ev.kind == "find"]
    found = [rec for rec in flight["steps"] if rec["found"]]
    assert len(finds) == report["finds"] == len(found) > 0
    for ev, rec in zip(finds, found):
        assert abs(ev.north - rec["north"]) < 0.6 and abs(ev.east - rec["east"]) < 0.6
    assert sum(f.finds for f in r.flights) == report["finds"]
    # the moves to the last find, against the pilot's count (once in five loaded runs the pilot's record put the
    # episodic find one move before the log's decisions did: a find reported while the next move was decided)
    assert abs(sum(f.moves_to_finds for f in r.flights) - report["found_steps"][-1]) <= 1, report["found_steps"]
    assert sum(f.refused for f in r.flights) == report["refused_moves"]
    assert sum(f.flagged for f in r.flights) == sum(row["flagged"] == "True" for row in live)
    # what each estimate's flight then did: the steps from a decision to the find that followed it
    first = r.steps[0]
    assert abs(first.flown_steps - report["found_steps"][0]) <= 1
    # each move drawn from where the decision was taken
    d = first.e.decision
    assert MOVES[d.action] in MOVES and 0 <= d.north <= 40 and 0 <= d.east <= 40
    # the telemetry beside it: the flight climbed to its altitude, the battery fell, the modes were logged
    assert max(r.series["alt"].v) > 4.0 and r.series["battery"].v[-1] < r.series["battery"].v[0]
    assert {"mode GUIDED", "armed"} <= {ev.text for ev in r.events if ev.kind == "mode"}


def test_the_command_writes_the_page_and_the_kml(flown, tmp_path):
    page, kml = tmp_path / "review.html", tmp_path / "path.kml"
    res = run_in_process("review", str(flown / "session.tlog"), "--out", str(page), "--kml", str(kml))
    assert res.returncode == 0, res.stderr
    r = read_review(flown / "session.tlog")
    assert f"review: {len(r.steps)} decisions from" in res.stderr
    html = page.read_text()
    assert "<script src=" not in html and "<link" not in html and "holds no agent decisions" not in html
    ns = "{http://www.opengis.net/kml/2.2}"
    root = ET.parse(kml).getroot()
    coords = root.find(f".//{ns}LineString/{ns}coordinates").text.split()
    assert len(coords) == len(r.track) > 10
    names = [p.text for p in root.iter(f"{ns}name")]
    assert sum("mailbox found" in n for n in names) == sum(f.finds for f in r.flights)


@needs_chromium
def test_the_page_in_chromium_steps_through_every_decision(flown, browser, tmp_path):
    from xdrone.review import write_review

    r = read_review(flown / "session.tlog")
    page = write_review(flown / "session.tlog", tmp_path / "review.html")
    browser.open(page, READY)
    assert browser.wait_text("sentence") == r.steps[0].e.long
    assert browser.wait_for(COUNT_JS % '"canvas"') >= 8  # square, two move charts, six timelines
    # every decision's explanation, shown when the slider is moved to it
    for i, s in enumerate(r.steps):
        browser.evaluate(f"{SLIDER}.value = {i}")
        assert browser.text_of("sentence") == s.e.long, i
        assert browser.text_of("short") == s.e.short, i
        assert browser.text_of("step-head").startswith(f"Decision {i + 1} of {len(r.steps)}: step {s.e.decision.step}")
        # the heat map shows this decision's posterior: its most likely cell is the brightest
        brightest = browser.evaluate("(() => { const a = Bokeh.documents[0].get_model_by_name('belief').data.a;"
                                     " let k = 0; for (let j = 1; j < a.length; j++) { if (a[j] > a[k]) k = j; }"
                                     " return k; })()")
        assert s.belief[brightest] == pytest.approx(s.belief.max(), rel=0.01), i
    # the arrow keys, as a person presses them
    browser.evaluate(f"{SLIDER}.value = 0")
    browser.press("ArrowRight", 39)
    assert browser.wait_for(f"{SLIDER}.value === 1") and browser.text_of("sentence") == r.steps[1].e.long
    browser.press("ArrowLeft", 37)
    assert browser.wait_for(f"{SLIDER}.value === 0") and browser.text_of("sentence") == r.steps[0].e.long
    shot = browser.screenshot(tmp_path / "review.png")
    assert shot.stat().st_size > 100_000
    assert browser.errors() == [] and offline(browser.requests()) == []
