"""The review of a real flight: both demo missions flown through the whole stack, their pages opened in Chromium.

Each mission (vehicle, station and pilot as processes over UDP) writes session.tlog; the review is checked
against what the mission itself recorded (report.json, flight.json, the live station's decisions.csv).
"""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from cli_support import run_in_process
from protocol.actions import MOVES
from test_review_browser import COUNT_JS, browser, needs_chromium, offline  # noqa: F401 (browser: a fixture)
from xdrone.review.data import read_review

pytestmark = pytest.mark.slow
READY = "window.Bokeh !== undefined && Bokeh.documents.length > 0 && document.readyState === 'complete'"
SLIDER = "Bokeh.documents[0].get_model_by_name('step')"
FIND_ROOT_JS = """(() => {
  function find(root) {
    if (root.querySelector('.sentence')) { return root; }
    for (const el of root.querySelectorAll('*')) { if (el.shadowRoot) { const f = find(el.shadowRoot); if (f) return f; } }
    return null;
  }
  window.reviewPanel = find(document);
  return window.reviewPanel !== null;
})()"""
MOVE_AT_JS = """(() => {
  const views = [];
  function walk(v) { views.push(v); for (const c of (v.child_views || [])) { walk(c); } }
  for (const v of Object.values(Bokeh.index)) { walk(v); }
  const plot = views.find((v) => v.model.title && v.model.title.text && v.model.title.text.startsWith('The square'));
  const m = [...Bokeh.documents[0].all_models].find((o) => o.type === 'ColumnDataSource' && o.data.x0).data;
  const k = %d, r = plot.el.getBoundingClientRect();
  return [r.left + plot.frame.x_scale.compute((m.x0[k] + m.x1[k]) / 2),
          r.top + plot.frame.y_scale.compute((m.y0[k] + m.y1[k]) / 2)];
})()"""
SHOW_JS = """(async () => {
  const doc = Bokeh.documents[0];
  doc.get_model_by_name('step').value = %d;
  await new Promise((done) => setTimeout(done, 0));
  const a = doc.get_model_by_name('belief').data.a;
  let k = 0;
  for (let j = 1; j < a.length; j++) { if (a[j] > a[k]) { k = j; } }
  const text = (cls) => window.reviewPanel.querySelector('.' + cls).innerText;
  return [text('sentence'), text('short'), text('step-head'), k];
})()"""


@pytest.fixture(params=["demo-episodic", "demo-non-episodic"])
def flown(request, demo_run):
    """A demo mission's output folder (the demo flown once for the test run)."""
    assert demo_run.returncode == 0, demo_run.stdout[-2000:] + demo_run.stderr[-2000:]
    return demo_run.out / request.param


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
    # every decision's explanation, shown when the slider is moved to it (one round trip per decision: the
    # panel's shadow root is found once, Bokeh renders the new text into it)
    browser.evaluate(FIND_ROOT_JS)
    for i, s in enumerate(r.steps):
        sentence, short, head, brightest = browser.evaluate(SHOW_JS % i)
        assert sentence == s.e.long and short == s.e.short, i
        assert head.startswith(f"Decision {i + 1} of {len(r.steps)}: step {s.e.decision.step}"), head
        # the heat map shows this decision's posterior: its brightest cell is the posterior's most likely one
        assert s.belief[brightest] == pytest.approx(s.belief.max(), rel=0.01), i
    # the arrow keys, as a person presses them
    browser.evaluate(f"{SLIDER}.value = 0")
    browser.press("ArrowRight", 39)
    assert browser.wait_for(f"{SLIDER}.value === 1") and browser.text_of("sentence") == r.steps[1].e.long
    browser.press("ArrowLeft", 37)
    assert browser.wait_for(f"{SLIDER}.value === 0") and browser.text_of("sentence") == r.steps[0].e.long
    # a click on a move on the square selects its step (a real mouse click at the move's middle)
    mids = [(s.e.decision.north + 0.4 * MOVES[s.e.decision.action][0], s.e.decision.east + 0.4 * MOVES[s.e.decision.action][1])
            for s in r.steps]
    alone = [i for i, (n, e) in enumerate(mids) if all(abs(n - n2) + abs(e - e2) > 1.0 for j, (n2, e2) in
                                                       enumerate(mids) if j != i)]  # a move no other one overlaps
    k = alone[len(alone) // 2]
    x, y = browser.evaluate(MOVE_AT_JS % k)
    for kind in ("mousePressed", "mouseReleased"):
        browser.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)
    assert browser.wait_for(f"{SLIDER}.value === {k}") and browser.text_of("sentence") == r.steps[k].e.long
    shot = browser.screenshot(tmp_path / "review.png")
    assert shot.stat().st_size > 100_000
    assert browser.errors() == [] and offline(browser.requests()) == []


def without_decisions(src: Path, out: Path, steps: set[int]) -> Path:
    """A copy of a tlog with the decision messages of these steps left out (as a lossy link loses them)."""
    import struct

    from introspection.replay import iter_log
    from protocol.decision import I_STEP, array_name

    with out.open("wb") as f:
        for m in iter_log(src):
            if m.get_type() == "DEBUG_FLOAT_ARRAY" and array_name(m) == "xrl" and int(m.data[I_STEP]) in steps:
                continue
            f.write(struct.pack(">Q", int(round(m._timestamp * 1e6))) + bytes(m.get_msgbuf()))
    return out


def test_lost_decisions_are_counted_once_and_marked(flown, tmp_path):
    from xdrone.review import write_review

    full = read_review(flown / "session.tlog")
    last = full.steps[-1].e.decision.step
    log = without_decisions(flown / "session.tlog", tmp_path / "lossy.tlog", {10, 11, last})
    r = read_review(log)
    assert len(r.steps) == len(full.steps) - 3 and r.lost_decisions == 3
    texts = [ev.text for ev in r.events if ev.kind == "lost"]
    # a gap in the steps, and the last decision known only by its companion message (nothing came after it)
    assert "2 decision(s) before step 12 missing" in texts
    assert f"companion of step {last} came, its decision did not" in texts
    assert "3 decisions lost or unreadable" in write_review(log, tmp_path / "lossy.html").read_text()


def test_a_damaged_flight_log_keeps_the_decisions_it_could_read(flown, tmp_path):
    from xdrone.review import write_review

    raw = bytearray((flown / "session.tlog").read_bytes())
    mid = len(raw) // 2
    raw[mid:mid + 2000] = bytes((k * 91 + 7) % 256 for k in range(2000))
    log = tmp_path / "damaged.tlog"
    log.write_bytes(bytes(raw))
    full, r = read_review(flown / "session.tlog"), read_review(log)
    # 2000 bytes of noise: most are skipped (a few may pass as the start of a frame the parser then drops)
    assert 0 < len(r.steps) < len(full.steps) and r.replay.bad_bytes >= 1500
    assert r.lost_decisions >= 1  # the decisions under the noise show as a gap
    html = write_review(log, tmp_path / "damaged.html").read_text()
    assert f"skipped {r.replay.bad_bytes} of {r.replay.size} bytes" in html
