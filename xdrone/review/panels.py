"""The review page's text: the selected step's panel, the log panel, the per-flight summary and the header (HTML)."""

from __future__ import annotations

import math
from html import escape

from protocol.actions import ACTIONS
from xdrone.review.data import Review, Step

KIND_STYLE = {"failsafe": "color:#b00;font-weight:bold", "warning": "color:#a60", "end": "color:#006;font-weight:bold",
              "mode": "color:#555", "lost": "color:#b00", "find": "color:#860;font-weight:bold", "text": ""}
TABLE = "border-collapse:collapse;font-size:12px"
CELL = "padding:1px 6px;border-bottom:1px solid #ddd;text-align:right"


def _num(v: float, fmt: str = "{:.1f}") -> str:
    return fmt.format(v) if v is not None and math.isfinite(v) else "–"


def _pct(v: float) -> str:
    return _num(100.0 * v, "{:.0f} %") if v is not None and math.isfinite(v) else "–"


def _row(cells: list[str], head: bool = False, style: str = "") -> str:
    tag = "th" if head else "td"
    return f"<tr style='{style}'>" + "".join(f"<{tag} style='{CELL}'>{c}</{tag}>" for c in cells) + "</tr>"


def step_panel(s: Step, index: int, total: int) -> str:
    """The selected decision: its sentence and short text, the four moves, the claims, the belief."""
    e, d = s.e, s.e.decision
    ext = e.extension
    flag = " <span style='color:#b00;font-weight:bold'>FLAGGED: another move clearly better</span>" if e.flagged else ""
    moved = ("<span style='color:#b00'> · move refused (leaves the square)</span>" if s.refused else "") + \
            ("<span style='color:#b00'> · move failed</span>" if s.failed else "")
    head = (f"<div class='step-head' style='font-size:15px;font-weight:bold'>Decision {index + 1} of {total}: step "
            f"{d.step}, episode {d.episode} at {s.t:.1f} s — moved {ACTIONS[d.action]}{flag}{moved}</div>")
    sentence = f"<p class='sentence' style='margin:4px 0;font-size:14px'>{escape(e.long)}</p>"
    short = f"<p class='short' style='margin:2px 0;font-family:monospace'>{escape(e.short)}</p>"
    rows = [_row(["move", f"success ({escape(e.method)})", "expected steps", "80 % interval", "paper's figure"], True)]
    for a, name in enumerate(ACTIONS):
        low = ext.steps_low[a] if ext is not None else math.nan
        high = ext.steps_high[a] if ext is not None else math.nan
        interval = f"{_num(low, '{:.0f}')}–{_num(high, '{:.0f}')}" if math.isfinite(low) else "–"
        style = "font-weight:bold;background:#eef" if a == d.action else ""
        rows.append(_row([name + (" (chosen)" if a == d.action else ""), _pct(e.probabilities[a]), _num(e.steps[a]),
                          interval, _pct(e.paper[a]) if e.paper else "–"], style=style))
    table = f"<table style='{TABLE}'>{''.join(rows)}</table>"
    claims = "".join(f"<li>{escape(c.better)} beats {escape(c.worse)} on {escape(c.measure)} by "
                     f"{_pct(c.difference) if c.measure == 'success' else _num(c.difference) + ' steps'}</li>"
                     for c in e.claims) or "<li>no order claimed</li>"
    flown = f"{s.flown_steps:.0f} steps to the find flown" if math.isfinite(s.flown_steps) else "no find followed"
    facts = (f"<p style='margin:2px 0;font-size:12px'>Position N{d.north:.1f} E{d.east:.1f}, range {d.range_m:.1f} m, "
             f"{d.found} found so far; then: {flown}. The readings put the mailbox {escape(s.belief_words)} "
             f"(heat map on the square).</p>")
    return head + sentence + short + table + f"<ul class='claims' style='margin:2px 0;font-size:12px'>{claims}</ul>" + facts


def log_panel(r: Review) -> str:
    """The vehicle's texts, failsafes, mode changes and the pilot's end reason, in log order."""
    shown = [ev for ev in r.events if ev.kind in ("text", "failsafe", "warning", "end", "mode", "lost")]
    closings = [text for _, text in r.replay.closings]
    rows = [_row(["time (s)", "kind", "text"], True)]
    rows += [f"<tr style='{KIND_STYLE.get(ev.kind, '')}'><td style='{CELL}'>{ev.t:.1f}</td><td style='{CELL}'>"
             f"{ev.kind}</td><td style='{CELL};text-align:left'>{escape(ev.text)}</td></tr>" for ev in shown]
    rows += [f"<tr style='{KIND_STYLE['end']}'><td style='{CELL}'></td><td style='{CELL}'>station</td>"
             f"<td style='{CELL};text-align:left'>{escape(t)}</td></tr>" for t in closings]
    return (f"<h3 style='margin:4px 0'>Log: vehicle texts, failsafes, modes, end of search ({len(shown)})</h3>"
            f"<div style='max-height:260px;overflow-y:auto'><table class='log' style='{TABLE}'>{''.join(rows)}"
            "</table></div>")


def summary_panel(r: Review) -> str:
    """Per flight: finds, moves against the shortest path, flagged decisions, estimates against what was flown."""
    if not r.flights:
        return ""
    rows = [_row(["pilot", "episode", "decisions", "finds", "moves to finds", "shortest path", "flagged",
                  "refused", "failed", "predicted steps (mean)", "flown steps (mean)", "in 80 % interval"], True)]
    for f in r.flights:
        pred = sum(f.predicted) / len(f.predicted) if f.predicted else math.nan
        flown = sum(f.flown) / len(f.flown) if f.flown else math.nan
        inside = f"{f.inside / f.with_interval:.0%} of {f.with_interval}" if f.with_interval else "–"
        rows.append(_row([f"{f.source[0]}/{f.source[1]}", str(f.episode), str(f.decisions), str(f.finds),
                          str(f.moves_to_finds) if f.finds else "–", str(f.shortest_to_finds) if f.finds else "–",
                          str(f.flagged), str(f.refused), str(f.failed), _num(pred), _num(flown), inside]))
    return ("<h3 style='margin:4px 0'>Summary per flight</h3>"
            "<p style='margin:2px 0;font-size:12px'>Moves to finds against the shortest path (cells from where the "
            "run started to the find); the chosen move's expected steps against the steps the flight then took to "
            "its next find (decisions with no find after them are left out).</p>"
            f"<table class='summary' style='{TABLE}'>{''.join(rows)}</table>")


def header(r: Review, size: int) -> str:
    """Title, the log, its counts, and what the page could not show (no decisions, skipped bytes)."""
    rep = r.replay
    notes = []
    if not r.steps:
        notes.append("<p class='no-decisions' style='color:#b00;font-weight:bold;margin:2px 0'>This log holds no agent "
                     "decisions (no DEBUG_FLOAT_ARRAY \"xrl\"): only its telemetry is shown.</p>")
    if r.mismatched:
        ids = ", ".join(f"{n} packets of message id {k}" for k, n in sorted(r.mismatched.items()))
        notes.append(f"<p class='damage' style='color:#a60;font-weight:bold;margin:2px 0'>Unread messages: skipped "
                     f"{rep.bad_bytes} of {rep.size} bytes, {ids}: whole packets whose checksum fails with this "
                     "reader's definition of the message (another dialect or an older definition); the rest of the "
                     "log read cleanly.</p>")
    elif rep.bad_bytes or rep.bad_packets:
        share = 100.0 * rep.bad_bytes / max(1, rep.size)
        notes.append(f"<p class='damage' style='color:#b00;font-weight:bold;margin:2px 0'>Damaged log: skipped "
                     f"{rep.bad_bytes} of {rep.size} bytes ({share:.1f} %) in {rep.bad_packets} unreadable packets; "
                     "the page shows what could be read.</p>")
    if r.lost_decisions:
        notes.append(f"<p class='lost' style='color:#b00;margin:2px 0'>{r.lost_decisions} "
                     f"decision{'s' if r.lost_decisions != 1 else ''} lost or unreadable (marked on the timeline).</p>")
    vehicle = f"{escape(r.vehicle_kind)} {r.vehicle[0]}/{r.vehicle[1]}" if r.vehicle else "no autopilot heard"
    flagged = sum(s.e.flagged for s in r.steps)
    finds = sum(f.finds for f in r.flights)
    return (f"<h2 style='margin:2px 0'>Flight review: {escape(r.path.name)}</h2>"
            f"<p style='margin:2px 0;font-size:12px'>{escape(str(r.path))} · {size} bytes · {rep.messages} messages · "
            f"{r.duration_s:.1f} s · vehicle {vehicle} · {len(r.steps)} decisions, {finds} finds, {flagged} flagged"
            f"{' · method ' + ', '.join(sorted({s.e.method for s in r.steps})) if r.steps else ''}</p>"
            + "".join(notes))
