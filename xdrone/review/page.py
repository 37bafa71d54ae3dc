"""The review page's Bokeh layout: the square, the selected step's panel and moves, the timelines, the log.

Bokeh (the library PX4 Flight Review is built on) draws every figure in the browser from data embedded in
the page; with `bokeh.resources.INLINE` its scripts are inlined too, so the page opens offline. The step
slider's callback is a Bokeh CustomJS: it copies the chosen decision's pre-computed values into the
plotted sources and swaps the panel's HTML; no figure is drawn by hand.
"""

from __future__ import annotations

import base64
import math
from pathlib import Path

import numpy as np
from bokeh.document import Document
from bokeh.embed import file_html
from bokeh.layouts import column, row
from bokeh.models import (Arrow, ColumnDataSource, CustomJS, Div, HoverTool, Range1d, Slider, Span, TapTool,
                          VeeHead, Whisker)
from bokeh.plotting import figure
from bokeh.resources import INLINE

from protocol.actions import ACTIONS, MOVES
from xdrone.review.data import CELL_M, SQUARE_M, Review, file_size
from xdrone.review.panels import header, log_panel, step_panel, summary_panel

COLOURS = {"left": "#1f77b4", "right": "#ff7f0e", "forward": "#2ca02c", "backward": "#d62728"}
"""Each move's colour: matplotlib's tab colours, as in the mission figure."""
WIDTH = 1250
TIMELINE_H = 130
EVENT_ROWS = ["mode", "find", "flagged", "refused", "lost", "text"]


def _clean(values) -> list:
    """Floats for the page's JSON: NaN and infinities become null (a gap in Bokeh)."""
    return [float(v) if v is not None and math.isfinite(float(v)) else None for v in values]


def _belief_code(w: np.ndarray) -> str:
    """A decision's posterior as base64 bytes, 255 at its most likely cell (1600 bytes instead of 1600 floats)."""
    top = float(w.max()) if w.size and w.max() > 0 else 1.0
    return base64.b64encode(np.round(255.0 * w / top).astype(np.uint8).tobytes()).decode()


def _square(r: Review, size: float):
    """The square seen from above (north up): fence, flown path, moves, finds, refused moves, belief, selection."""
    # a log without decisions is another vehicle's flight: its path's extent, no task square
    x0, x1, y0, y1 = (-1.5, size + 1.5, -1.5, size + 1.5) if r.steps else r.extent()
    p = figure(width=540, height=640, match_aspect=True, x_range=Range1d(x0, x1), y_range=Range1d(y0, y1),
               title="The square from above (north up)" if r.steps else "The flown path from above (north up)",
               x_axis_label="east (m)", y_axis_label="north (m)", tools="pan,wheel_zoom,box_zoom,reset,save")
    cells = int(round(SQUARE_M / CELL_M))
    c = (np.arange(cells) + 0.5) * CELL_M
    n, e = np.meshgrid(c, c, indexing="ij")
    first = r.steps[0].belief if r.steps else np.zeros(cells * cells)
    top = float(first.max()) if first.max() > 0 else 1.0
    heat = ColumnDataSource({"x": e.ravel(), "y": n.ravel(), "a": 0.85 * first / top}, name="belief")
    if r.steps:
        p.rect("x", "y", CELL_M, CELL_M, source=heat, fill_color="firebrick", fill_alpha="a", line_color=None,
               legend_label="belief over the mailbox position")
        p.quad(left=[0], right=[size], bottom=[0], top=[size], fill_color=None, line_color="#b00",
               line_dash="dashed", line_width=2, legend_label="fence (the task's square)")
    north, east = r.series["north"], r.series["east"]
    if north.t:
        p.line(east.v, north.v, color="#888", line_width=1.5, legend_label="flown path")
        p.scatter([east.v[0]], [north.v[0]], size=9, color="black", legend_label="first position in the log")
    moves = selection = None
    if r.steps:
        d = [s.e.decision for s in r.steps]
        src = ColumnDataSource({
            "x0": [x.east for x in d], "y0": [x.north for x in d],
            "x1": [x.east + 0.8 * MOVES[x.action][1] for x in d], "y1": [x.north + 0.8 * MOVES[x.action][0] for x in d],
            "colour": [COLOURS[ACTIONS[x.action]] for x in d], "step": [x.step for x in d],
            "move": [ACTIONS[x.action] for x in d],
            "p": _clean(s.e.probabilities[s.e.decision.action] * 100 for s in r.steps),
            "alpha": [0.3 + 0.7 * s.e.probabilities[s.e.decision.action] for s in r.steps]})
        moves = p.segment("x0", "y0", "x1", "y1", source=src, line_color="colour", line_alpha="alpha", line_width=3)
        p.add_tools(HoverTool(renderers=[moves], tooltips=[("step", "@step"), ("move", "@move"), ("success", "@p{0} %")]))
        p.add_layout(Arrow(end=VeeHead(size=7, fill_color="black", line_color=None), source=src, x_start="x0",
                           y_start="y0", x_end="x1", y_end="y1", line_color=None))
        for a in ACTIONS:  # legend entries only: drawn off the square (an empty renderer shows no swatch)
            p.line([-99, -98], [-99, -99], color=COLOURS[a], line_width=3, legend_label=f"move {a}")
        bad = [s for s in r.steps if s.refused or s.failed]
        if bad:
            p.scatter([s.e.decision.east for s in bad], [s.e.decision.north for s in bad], marker="x", size=14,
                      color="#b00", line_width=3, legend_label="refused or failed move")
        first_d = d[0]
        selection = ColumnDataSource({"x": [first_d.east], "y": [first_d.north]}, name="selected")
        p.scatter("x", "y", source=selection, size=16, fill_color=None, line_color="black", line_width=3,
                  legend_label="selected step")
    finds = [ev for ev in r.events if ev.kind == "find"]
    if finds:
        p.scatter([ev.east for ev in finds], [ev.north for ev in finds], marker="star", size=22, fill_color="gold",
                  line_color="black", legend_label="mailbox found")
    if not p.renderers:
        p.text([(x0 + x1) / 2], [(y0 + y1) / 2], text=["no position in this log"], text_align="center")
        return p, heat, selection, moves
    p.legend.label_text_font_size = "9px"
    p.legend.click_policy = "hide"
    p.legend.ncols = 3
    p.add_layout(p.legend[0], "below")  # beside the path it would hide part of the square
    return p, heat, selection, moves


def _moves(r: Review):
    """The four moves at the selected step: success (shown and the paper's figure) and expected steps (80 %)."""
    rows = []
    for s in r.steps:
        e, ext = s.e, s.e.extension
        rows.append({"success": _clean(100 * v for v in e.probabilities),
                     "paper": _clean(100 * v for v in (e.paper or (math.nan,) * 4)),
                     "steps": _clean(e.steps),
                     "low": _clean(ext.steps_low if ext else (math.nan,) * 4),
                     "high": _clean(ext.steps_high if ext else (math.nan,) * 4)})
    now = ColumnDataSource({"move": list(ACTIONS), "colour": [COLOURS[a] for a in ACTIONS], **rows[0]}, name="moves")
    ps = figure(width=330, height=240, x_range=list(ACTIONS), y_range=Range1d(0, 105), toolbar_location=None,
                title="success (%): shown estimate | paper's figure")
    ps.vbar(x="move", top="success", width=0.45, source=now, fill_color="colour", line_color=None,
            legend_label="shown")
    ps.scatter(x="move", y="paper", source=now, marker="dash", size=30, line_width=3, color="black",
               legend_label="paper's figure")
    ps.legend.label_text_font_size = "9px"
    ps.legend.location = "bottom_right"
    pt = figure(width=330, height=240, x_range=list(ACTIONS), toolbar_location=None,
                title="expected steps to the find (80 % interval)")
    pt.vbar(x="move", top="steps", width=0.45, source=now, fill_color="colour", fill_alpha=0.6, line_color=None)
    pt.add_layout(Whisker(source=now, base="move", lower="low", upper="high", line_width=2))
    return row(ps, pt), now, rows


def _timeline(title: str, x_range, y_label: str, spans: list):
    p = figure(width=WIDTH, height=TIMELINE_H, x_range=x_range, title=title, y_axis_label=y_label,
               tools="xpan,xwheel_zoom,reset", toolbar_location="right")
    p.title.text_font_size = "11px"
    span = Span(location=0, dimension="height", line_color="black", line_width=2, line_alpha=0.6)
    p.add_layout(span)
    spans.append(span)
    return p


def _timelines(r: Review, sel_spans: list) -> list:
    """Chosen move's success and steps, events (modes, finds, flagged, refused, lost, texts), altitude, battery, wind."""
    x_range = Range1d(0, max(r.duration_s, 1.0))
    out = []
    if r.steps:
        t = [s.t for s in r.steps]
        chosen = [s.e.decision.action for s in r.steps]
        p = _timeline("chosen move: success (%); flagged decisions in red", x_range, "%", sel_spans)
        p.line(t, _clean(100 * s.e.probabilities[c] for s, c in zip(r.steps, chosen)), color="#2060a0")
        p.scatter(t, _clean(100 * s.e.probabilities[c] for s, c in zip(r.steps, chosen)), size=4, color="#2060a0")
        flagged = [s for s in r.steps if s.e.flagged]
        if flagged:
            p.scatter([s.t for s in flagged], [100 * s.e.probabilities[s.e.decision.action] for s in flagged],
                      size=9, color="#b00")
        out.append(p)
        p = _timeline("chosen move: expected steps (band: 80 % interval) and the steps then flown (dots)", x_range,
                      "steps", sel_spans)
        lows = _clean(s.e.extension.steps_low[c] if s.e.extension else math.nan for s, c in zip(r.steps, chosen))
        highs = _clean(s.e.extension.steps_high[c] if s.e.extension else math.nan for s, c in zip(r.steps, chosen))
        if any(v is not None for v in lows):
            p.varea(x=t, y1=[v if v is not None else math.nan for v in lows],
                    y2=[v if v is not None else math.nan for v in highs], fill_color="#9cf", fill_alpha=0.5)
        p.line(t, _clean(s.e.steps[c] for s, c in zip(r.steps, chosen)), color="#2060a0")
        p.scatter(t, _clean(s.flown_steps for s in r.steps), size=4, color="black")
        out.append(p)
    ev_rows = [(ev.t, ev.kind if ev.kind in EVENT_ROWS else "text", ev.text) for ev in r.events]
    ev_rows += [(s.t, "flagged", f"step {s.e.decision.step} flagged") for s in r.steps if s.e.flagged]
    ev_rows += [(s.t, "refused", f"step {s.e.decision.step}: move {'refused' if s.refused else 'failed'}")
                for s in r.steps if s.refused or s.failed]
    p = figure(width=WIDTH, height=170, x_range=x_range, y_range=EVENT_ROWS[::-1], tools="xpan,xwheel_zoom,reset",
               title="events: mode changes, finds, flagged decisions, refused moves, lost decisions, vehicle texts")
    p.title.text_font_size = "11px"
    src = ColumnDataSource({"t": [e[0] for e in ev_rows], "row": [e[1] for e in ev_rows],
                            "text": [e[2] for e in ev_rows]})
    dots = p.scatter("t", "row", source=src, size=8, color="#444")
    p.add_tools(HoverTool(renderers=[dots], tooltips=[("t", "@t{0.0} s"), ("", "@text")]))
    span = Span(location=0, dimension="height", line_color="black", line_width=2, line_alpha=0.6)
    p.add_layout(span)
    sel_spans.append(span)
    out.append(p)
    battery = "battery remaining" if r.battery_unit == "%" else "battery voltage (the log has no charge estimate)"
    for key, title, unit in (("alt", "altitude above home", "m"), ("battery", battery, r.battery_unit),
                             ("wind", f"wind ({r.wind_source or 'not in this log'})", "m/s")):
        s = r.series[key]
        p = _timeline(title, x_range, unit, sel_spans)
        if s.t:
            p.line(s.t, s.v, color="#2060a0")
        else:
            p.text([x_range.end / 2], [0], text=["not in this log"], text_align="center")
        out.append(p)
    return out


STEP_JS = """
const n = panels.length;
const i = Math.min(Math.max(Math.round(slider.value), 0), n - 1);
panel.text = panels[i];
for (const key of ["success", "paper", "steps", "low", "high"]) {
  const col = now.data[key];
  for (let j = 0; j < col.length; j++) { const v = rows[i][key][j]; col[j] = (v === null) ? NaN : v; }
}
now.change.emit();
selected.data.x[0] = xs[i]; selected.data.y[0] = ys[i]; selected.change.emit();
const raw = atob(beliefs[i]); const a = heat.data.a;
for (let k = 0; k < raw.length; k++) { a[k] = 0.85 * raw.charCodeAt(k) / 255; }
heat.change.emit();
for (const s of spans) { s.location = times[i]; }
"""
KEYS_JS = """
document.addEventListener("keydown", (ev) => {
  const step = {ArrowRight: 1, ArrowUp: 1, ArrowLeft: -1, ArrowDown: -1, PageUp: 10, PageDown: -10}[ev.key];
  // the slider's own handle, when focused, steps it already (and marks the event handled)
  if (step === undefined || ev.defaultPrevented) { return; }
  ev.preventDefault();
  slider.value = Math.min(Math.max(slider.value + step, slider.start), slider.end);
});
"""
TAP_JS = "const k = moves.selected.indices; if (k.length) { slider.value = k[0]; }"


def build_page(r: Review) -> str:
    """The whole page's HTML (Bokeh's scripts inlined)."""
    size = r.size
    spans: list = []
    square, heat, selected, moves = _square(r, size)
    top = [Div(text=header(r, file_size(r.path)), width=WIDTH)]
    timelines = _timelines(r, spans)
    if r.steps:
        panels = [step_panel(s, i, len(r.steps)) for i, s in enumerate(r.steps)]
        panel = Div(text=panels[0], width=680, name="panel", styles={"min-height": "220px"})
        bars, now, rows = _moves(r)
        slider = Slider(start=0, end=max(1, len(r.steps) - 1), value=0, step=1, width=680, name="step",
                        title="decision (slider, arrow keys, or click a move on the square)")
        args = dict(slider=slider, panel=panel, panels=panels, now=now, rows=rows, selected=selected, heat=heat,
                    beliefs=[_belief_code(s.belief) for s in r.steps], spans=spans, times=[s.t for s in r.steps],
                    xs=[s.e.decision.east for s in r.steps], ys=[s.e.decision.north for s in r.steps])
        slider.js_on_change("value", CustomJS(args=args, code=STEP_JS))
        square.add_tools(TapTool(renderers=[moves]))
        moves.data_source.selected.js_on_change("indices", CustomJS(args=dict(moves=moves.data_source, slider=slider),
                                                                    code=TAP_JS))
        for sp in spans:
            sp.location = r.steps[0].t
        main = row(square, column(slider, panel, bars))
    else:
        slider = None
        main = row(square, Div(text="<p>No decisions to step through: the square shows the flown path (metres "
                                    "from home, or from the first GPS fix).</p>", width=600))
    bottom = [Div(text=summary_panel(r), width=WIDTH), Div(text=log_panel(r), width=WIDTH)]
    doc = Document()
    doc.add_root(column(*top, main, *timelines, *bottom))
    if slider is not None:  # a document event: the keys work wherever the focus is
        doc.js_on_event("document_ready", CustomJS(args=dict(slider=slider), code=KEYS_JS))
    return file_html(doc, INLINE, title=f"Flight review: {r.path.name}")


def write_page(r: Review, out: Path) -> Path:
    """Write the page; the folder is created."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(build_page(r), encoding="utf-8")
    return out
