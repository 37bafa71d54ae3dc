"""A flight review's data: one tlog read into the arrays and records the page plots.

The decisions and their explanations come from the project's own replay (`introspection.replay.replay_log`,
the same core as the live station); this module adds what the replay does not keep: each decision's time in
the log, the vehicle's telemetry (position, altitude, battery, wind, modes), the belief over the mailbox
position as a grid per decision (the explainer keeps only its description), the finds, the refused and
failed moves, the decisions lost on the link, and what each estimate's flight then did.
"""

from __future__ import annotations

import math
import os
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from introspection.metrics import interval_share
from introspection.explainer import Explanation
from introspection.replay import TIMESTAMP_BYTES, ReplayResult, iter_log, replay_log
from protocol.actions import MOVES
from protocol.decision import DECISION_NAME, I_EPISODE, I_STEP, array_name
from protocol.decision_extension import EXTENSION_NAME
from protocol.mailbox_posterior import RANGE_SIGMA_M, ReadingRun, belief_of
from protocol.mavlink import STATION_COMPID

SQUARE_M = 40.0
"""The task's square (the explainer's belief and the vehicle's default fence use the same)."""
CELL_M = 1.0
GCS_TYPE = mavutil.mavlink.MAV_TYPE_GCS
NO_AUTOPILOT = mavutil.mavlink.MAV_AUTOPILOT_INVALID
FAILSAFE_WORDS = ("failsafe", "fence", "breach", "crash", "emergency", "lost", "low battery")
CRC_FAIL = re.compile(r"invalid MAVLink CRC in msgID (\d+)")


@dataclass
class Series:
    """One telemetry quantity over log time (seconds since the log's first message)."""

    t: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)

    def add(self, t: float, v: float) -> None:
        """Append a finite sample."""
        if math.isfinite(v):
            self.t.append(t)
            self.v.append(float(v))


@dataclass
class Event:
    """Something that happened at one time: a mode change, a find, a lost decision, a refused move, a text."""

    t: float
    kind: str
    text: str
    north: float = math.nan
    east: float = math.nan
    key: tuple = ()
    """A lost decision's (source, episode, step), where known."""
    vehicle_s: float = math.nan
    """The vehicle's own time of it (time_boot_ms), where the message carries one."""


@dataclass
class Step:
    """One decision as the page shows it."""

    e: Explanation
    t: float
    """Log time of the decision message."""
    belief: np.ndarray
    """Posterior weight per cell (north-major, SQUARE_M / CELL_M squared cells)."""
    belief_words: str
    flown_steps: float = math.nan
    """Steps from this decision to the find that ended its run (NaN: no find followed)."""
    refused: bool = False
    """The chosen move leaves the square (the fence refuses it)."""
    failed: bool = False
    """The vehicle did not complete the move (the decision's failed-move counter rose after it)."""


@dataclass
class Flight:
    """Per episode of one pilot: the summary the page's table shows."""

    source: tuple[int, int]
    episode: int
    decisions: int = 0
    finds: int = 0
    moves_to_finds: int = 0
    shortest_to_finds: int = 0
    flagged: int = 0
    refused: int = 0
    failed: int = 0
    predicted: list[float] = field(default_factory=list)
    """Chosen move's expected steps where a find followed (paired with `flown`)."""
    flown: list[float] = field(default_factory=list)
    inside: float = 0.0
    with_interval: int = 0
    """Decisions with a find after them and an 80 % interval; `inside` of them held the flown steps."""


@dataclass
class Review:
    """Everything the page shows of one log."""

    path: Path
    replay: ReplayResult
    steps: list[Step]
    series: dict[str, Series]
    events: list[Event]
    flights: list[Flight]
    vehicle: tuple[int, int] | None
    vehicle_kind: str
    duration_s: float
    wind_source: str
    track: list[tuple[float, float, float, float]]
    """(log time, lat, lon, alt MSL) of the vehicle, for KML."""
    lost_decisions: int = 0
    battery_unit: str = "%"
    """"%" remaining, or "V" where the log has no charge estimate."""
    mismatched: dict[int, int] = field(default_factory=dict)
    """Message id -> whole packets whose checksum fails with this reader's definition of that message (another
    dialect or an older definition), when these are every byte skipped: the log is not damaged."""

    @property
    def size(self) -> float:
        """The square's side: the task's square, grown to hold what was flown."""
        pts = self.series["north"].v + self.series["east"].v
        return max([SQUARE_M, *(math.ceil(p) for p in pts)]) if pts else SQUARE_M

    def extent(self) -> tuple[float, float, float, float]:
        """(east min, east max, north min, north max) of the flown path, a square of at least 10 m."""
        n, e = self.series["north"].v or [0.0], self.series["east"].v or [0.0]
        side = max(10.0, max(n) - min(n), max(e) - min(e)) * 1.1
        cn, ce = (max(n) + min(n)) / 2, (max(e) + min(e)) / 2
        return ce - side / 2, ce + side / 2, cn - side / 2, cn + side / 2


def vehicle_of(msg) -> tuple[int, int] | None:
    """(sysid, compid) of a HEARTBEAT from an autopilot (not a ground station, camera or companion)."""
    if msg.get_type() != "HEARTBEAT" or msg.type == GCS_TYPE or msg.autopilot == NO_AUTOPILOT:
        return None
    return (msg.get_srcSystem(), msg.get_srcComponent())


def _telemetry(path: Path):
    """One pass over the log: telemetry of the first autopilot heard, decision times, lost decisions."""
    series = {k: Series() for k in ("north", "east", "alt", "battery", "wind", "gnorth", "geast")}
    events: list[Event] = []
    times: dict[tuple, float] = {}
    companions: dict[tuple, float] = {}
    track: list[tuple[float, float, float, float]] = []
    vehicle, kind, mode, armed, t0, wind_msg, finds = None, "", None, None, None, False, None
    origin, crc_failed, crc_bytes, airspeeds = None, Counter(), 0, set()
    for msg in iter_log(path):
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            if (m := CRC_FAIL.match(msg.reason)) is not None:
                crc_failed[int(m.group(1))] += 1
                crc_bytes += TIMESTAMP_BYTES + len(msg.data)
            continue
        stamp = float(getattr(msg, "_timestamp", 0.0) or 0.0)
        t0 = stamp if t0 is None else t0
        t = stamp - t0
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if mtype == "DEBUG_FLOAT_ARRAY":
            key = _array_key(msg, src)
            if key is not None and key[0] == DECISION_NAME:
                times.setdefault((*key[1:], int(msg.time_usec)), t)
                companions.pop(key[1:], None)
            elif key is not None:
                companions.setdefault(key[1:], t)
            continue
        if vehicle is None and (found := vehicle_of(msg)) is not None:
            vehicle, kind = found, _vehicle_kind(msg)
        if src != vehicle:
            continue
        if mtype == "HEARTBEAT":
            now = mavutil.mode_string_v10(msg)
            if now != mode:
                events.append(Event(t, "mode", f"mode {now}"))
                mode = now
            is_armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if is_armed != armed:
                events.append(Event(t, "mode", "armed" if is_armed else "disarmed"))
                armed = is_armed
        elif mtype == "LOCAL_POSITION_NED":
            series["north"].add(t, msg.x)
            series["east"].add(t, msg.y)
            series.setdefault("lpn_alt", Series()).add(t, -msg.z)
        elif mtype == "GLOBAL_POSITION_INT" and (msg.lat or msg.lon):
            series["alt"].add(t, msg.relative_alt / 1000.0)
            track.append((t, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0))
            origin = origin or (msg.lat / 1e7, msg.lon / 1e7)
            n, e = _ne(origin, msg.lat / 1e7, msg.lon / 1e7)
            series["gnorth"].add(t, n)
            series["geast"].add(t, e)
        elif mtype == "SYS_STATUS":
            if msg.battery_remaining >= 0:
                series["battery"].add(t, msg.battery_remaining)
            elif 0 < msg.voltage_battery < 65535:  # no charge estimate: the pack's voltage instead
                series.setdefault("battery_v", Series()).add(t, msg.voltage_battery / 1000.0)
        elif mtype == "BATTERY_STATUS" and msg.battery_remaining >= 0 and not series["battery"].t:
            series.setdefault("battery_status", Series()).add(t, msg.battery_remaining)
        elif mtype == "WIND":
            if not wind_msg:
                series["wind"], wind_msg = Series(), True
            series["wind"].add(t, msg.speed)
        elif mtype == "VFR_HUD" and not wind_msg:
            series["wind"].add(t, abs(msg.airspeed - msg.groundspeed))
            airspeeds.add("zero" if msg.airspeed == 0 else "ground" if msg.airspeed == msg.groundspeed else "air")
        elif mtype == "DISTANCE_SENSOR":
            # our vehicle's range sensor counts the finds in its id (docs/interfaces.md); used only with decisions
            if finds is not None and msg.id > finds:
                events.append(Event(t, "find-sensor", "mailbox found", vehicle_s=msg.time_boot_ms / 1000.0))
            finds = msg.id
    for name, fallback in (("alt", "lpn_alt"), ("battery", "battery_status"), ("battery", "battery_v")):
        if not series[name].t and fallback in series:
            series[name] = series[fallback]
    if not series["north"].t and series["gnorth"].t:  # no local frame: metres from the first GPS fix
        series["north"], series["east"] = series["gnorth"], series["geast"]
    battery_unit = "V" if series["battery"] is series.get("battery_v") else "%"
    wind_source = "WIND" if wind_msg else "VFR_HUD airspeed - groundspeed" if series["wind"].t else ""
    if not wind_msg and airspeeds == {"zero"}:  # no airspeed at all (ArduSub sends 0): the difference is no wind
        series["wind"], wind_source = Series(), ""
    elif not wind_msg and "air" not in airspeeds and series["wind"].t:
        # ArduCopter without an airspeed sensor sends its groundspeed; our vehicle in calm air does the same
        wind_source = "VFR_HUD airspeed = groundspeed throughout: calm air, or no airspeed sensor"
    duration = (stamp - t0) if t0 is not None else 0.0
    lost = [Event(t, "lost", f"companion of step {k[2]} came, its decision did not", key=k) for k, t in companions.items()]
    return (series, events + lost, times, track, vehicle, kind, duration, (wind_source, battery_unit), t0 or 0.0,
            (crc_failed, crc_bytes))


def _array_key(msg, src: tuple[int, int]) -> tuple | None:
    """(name, source, episode, step) of a decision or its companion; None for other arrays and unreadable ones."""
    name = array_name(msg)
    if name not in (DECISION_NAME, EXTENSION_NAME) or len(msg.data) <= I_STEP:
        return None
    episode, step = (msg.data[I_EPISODE], msg.data[I_STEP]) if name == DECISION_NAME else (msg.data[2], msg.data[1])
    if not (math.isfinite(episode) and math.isfinite(step)):
        return None  # the replay refuses such a decision too
    return (name, src, int(episode), int(step))


def _vehicle_kind(msg) -> str:
    """ "ARDUPILOTMEGA QUADROTOR": the autopilot and frame a HEARTBEAT names."""
    enums = mavutil.mavlink.enums
    autopilot = enums["MAV_AUTOPILOT"].get(msg.autopilot)
    frame = enums["MAV_TYPE"].get(msg.type)
    return " ".join([autopilot.name.removeprefix("MAV_AUTOPILOT_") if autopilot else f"autopilot {msg.autopilot}",
                     frame.name.removeprefix("MAV_TYPE_") if frame else f"type {msg.type}"])


def _ne(origin: tuple[float, float], lat: float, lon: float) -> tuple[float, float]:
    """Metres north and east of origin (flat earth: a flight review spans a few hundred metres)."""
    r = 6378137.0
    return (math.radians(lat - origin[0]) * r, math.radians(lon - origin[1]) * r * math.cos(math.radians(origin[0])))


def _beliefs(explanations: list[Explanation]) -> list[tuple[np.ndarray, str]]:
    """Each decision's posterior grid, from the readings since its pilot's last find, as the explainer weighs them."""
    runs: dict[tuple[int, int], ReadingRun] = {}
    out = []
    for e in explanations:
        run = runs.setdefault(e.source, ReadingRun())
        readings = run.add(e.decision)
        # the explainer's rule: the pilot's learnt range noise (its interval's top) where the companion carried it
        carried = e.extension.range_sigma if e.extension is not None else (math.nan,) * 3
        sigma = max(carried[0], carried[2]) if all(map(math.isfinite, carried)) else RANGE_SIGMA_M
        belief, w, _ = belief_of(readings, size=SQUARE_M, cell=CELL_M, range_sigma=sigma, run=run)
        out.append((w, belief.words()))
    return out


def _outcomes(steps: list[Step], events: list[Event]) -> tuple[list[Flight], int]:
    """Finds, refused and failed moves, lost decisions, and the flown steps per decision; flights' summaries."""
    flights: dict[tuple, Flight] = {}
    gaps: set[tuple] = set()
    by_pilot: dict[tuple[int, int], list[Step]] = {}
    for s in steps:
        by_pilot.setdefault(s.e.source, []).append(s)
    for source, run in by_pilot.items():
        start = 0
        for i, s in enumerate(run):
            d = s.e.decision
            f = flights.setdefault((source, d.episode), Flight(source, d.episode))
            f.decisions += 1
            f.flagged += int(s.e.flagged)
            dn, de = MOVES[d.action]
            s.refused = not (0 <= d.north + dn < SQUARE_M and 0 <= d.east + de < SQUARE_M)
            nxt = run[i + 1].e.decision if i + 1 < len(run) else None
            f.refused += int(s.refused)
            if nxt is not None and nxt.episode == d.episode:
                s.failed = nxt.moves_failed > d.moves_failed
                f.failed += int(s.failed)
                if nxt.step > d.step + 1:
                    gaps.update((source, d.episode, k) for k in range(d.step + 1, nxt.step))
                    events.append(Event(run[i + 1].t, "lost", f"{nxt.step - d.step - 1} decision(s) before step "
                                                             f"{nxt.step} missing", nxt.north, nxt.east))
            if nxt is not None and nxt.episode == d.episode:
                found = nxt.found > d.found
            else:  # the run's last decision: a find the vehicle's range sensor counted after it, before the next
                # decision, on the vehicle's clock (a station that shares a held pilot's link hears no streams while
                # the clock is held, so the sensor's first count of an earlier find can reach the log late)
                until = nxt.time_usec / 1e6 if nxt is not None else math.inf
                found = any(ev.kind == "find-sensor" and d.time_usec / 1e6 < ev.vehicle_s < until for ev in events)
            if nxt is not None and nxt.episode != d.episode:
                start = i + 1
            if not found:
                continue
            north, east = d.north + dn, d.east + de
            events.append(Event(s.t, "find", f"mailbox found by step {d.step}'s move", north, east))
            f.finds += 1
            first = run[start].e.decision
            f.moves_to_finds += i - start + 1
            f.shortest_to_finds += int(round(abs(north - first.north) + abs(east - first.east)))
            for k in range(start, i + 1):
                run[k].flown_steps = float(i - k + 1)
                e = run[k].e
                c = e.decision.action
                if math.isfinite(e.steps[c]):
                    f.predicted.append(e.steps[c])
                    f.flown.append(float(i - k + 1))
                if e.extension is not None and math.isfinite(e.extension.steps_low[c]):
                    f.with_interval += 1
                    f.inside += float(interval_share(e.extension.steps_low[c], e.extension.steps_high[c], i - k + 1))
            start = i + 1
    # a companion whose decision never came is a lost decision, counted once where a gap in the steps shows it too
    events[:] = [ev for ev in events if ev.kind != "find-sensor" and not (ev.kind == "lost" and ev.key in gaps)]
    return list(flights.values()), len(gaps | {ev.key for ev in events if ev.kind == "lost" and ev.key})


def read_review(path: str | Path) -> Review:
    """Read a tlog into a Review (OSError when unreadable); a log without decisions gives telemetry only."""
    path = Path(path)
    result = replay_log(path)
    series, events, times, track, vehicle, kind, duration, (wind_source, battery_unit), t0, crc = _telemetry(path)
    steps = []
    for e, (w, words) in zip(result.explanations, _beliefs(result.explanations)):
        d = e.decision
        t = times.get((e.source, d.episode, d.step, d.time_usec), steps[-1].t if steps else 0.0)
        steps.append(Step(e, t, w, words))
    for txt in result.texts:
        if txt.compid == STATION_COMPID:
            continue
        low = txt.text.lower()
        kind_of = "end" if low.startswith("search ended") else \
            "failsafe" if any(w in low for w in FAILSAFE_WORDS) else "warning" if txt.severity <= 4 else "text"
        events.append(Event(max(0.0, txt.timestamp - t0) if txt.timestamp else 0.0, kind_of, txt.text))
    flights, lost = _outcomes(steps, events)
    lost += len(result.invalid_decisions)
    events.sort(key=lambda ev: ev.t)
    # the same message failing its checksum again and again, whole packets making up every skipped byte: a
    # definition this reader does not share (one corrupted packet fails once, and noise leaves bytes in no packet)
    crc_failed, crc_bytes = crc
    mismatched = dict(crc_failed) if crc_failed and crc_bytes == result.bad_bytes and \
        sum(crc_failed.values()) == result.bad_packets and min(crc_failed.values()) > 1 else {}
    return Review(path, result, steps, series, events, flights, vehicle, kind, duration, wind_source, track, lost,
                  battery_unit, mismatched)


def file_size(path: Path) -> int:
    """Bytes of the log (for the page's header)."""
    return os.path.getsize(path)
