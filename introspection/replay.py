"""Offline replay of a .tlog: the same explanations as the live station, from the same core.

The log is read with pymavlink's own tlog reader, mavutil.mavmmaplog (robust parsing: corrupt
bytes come back as BAD_DATA and the reader resynchronises on the next packet and timestamp).
Bytes that belong to no good, timestamped packet are counted: file size minus (8 + packet
length) of every good message, so a truncated tail counts too.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from introspection.explainer import HIGH_COLUMNS, LOW_COLUMNS, PAPER_COLUMNS, STEP_COLUMNS, Explainer, Explanation, claims_json
from introspection.once import SeenDecisions
from protocol.actions import P_COLUMNS, Q_COLUMNS
from protocol.decision import Decision, is_decision
from protocol.decision_extension import DecisionExtension, is_extension
from protocol.mavlink import STATION_COMPID, open_log
from protocol.statustext import Reassembler, StatusText

TIMESTAMP_BYTES = 8


@dataclass
class ReplayResult:
    """Everything a replay found in one log."""

    path: Path
    size: int = 0
    messages: int = 0
    good_bytes: int = 0
    bad_packets: int = 0
    explanations: list[Explanation] = field(default_factory=list)
    invalid_decisions: list[str] = field(default_factory=list)
    texts: list[StatusText] = field(default_factory=list)
    duplicate_decisions: int = 0
    """Repeats of a decision already explained (a duplicating link): recorded, explained once."""
    closings: list[tuple[int, str]] = field(default_factory=list)
    """(decisions explained before it, text): the station's closing texts on a pilot's end of search."""

    @property
    def bad_bytes(self) -> int:
        """Bytes of the file that belong to no good timestamped packet (corruption, truncation)."""
        return max(0, self.size - self.good_bytes)

    def regenerated_texts(self) -> list[str]:
        """The station texts the replay regenerates, in the order the live station sends them."""
        out, closing = [], iter(self.closings)
        nxt = next(closing, None)
        for i, e in enumerate(self.explanations):
            while nxt is not None and nxt[0] == i:
                out.append(nxt[1])
                nxt = next(closing, None)
            out.extend(e.texts)
        while nxt is not None:
            out.append(nxt[1])
            nxt = next(closing, None)
        return out

    def station_texts(self, sysid: int | None = None, compid: int = STATION_COMPID) -> list[str]:
        """The (reassembled) STATUSTEXTs a live station sent, as recorded in the log.

        A station is component 190 of system 252 by default, or of the vehicle's system when run
        with --sysid for MAVSDK; sysid=None accepts any system.
        """
        return [t.text for t in self.texts if t.compid == compid and (sysid is None or t.sysid == sysid)]

    def first_difference(self) -> int | None:
        """Index of the first text where the log's live station texts and the regenerated ones differ."""
        live, regenerated = self.station_texts(), self.regenerated_texts()
        for i, (a, b) in enumerate(zip(live, regenerated)):
            if a != b:
                return i
        return None if len(live) == len(regenerated) else min(len(live), len(regenerated))

    def live_match(self) -> bool | None:
        """True/False: the log's live station texts equal the regenerated ones; None: no live texts in the log."""
        live = self.station_texts()
        return None if not live else live == self.regenerated_texts()


def iter_log(path: str | Path) -> Iterator[Any]:
    """Every message of a tlog (BAD_DATA included), through pymavlink's reader."""
    conn = open_log(path)
    try:
        while True:
            msg = conn.recv_msg()
            if msg is None:
                return
            yield msg
    finally:
        conn.close()


def replay_log(path: str | Path, explainer: Explainer | None = None) -> ReplayResult:
    """Read a tlog, explain every decision in it, reassemble its STATUSTEXTs; OSError if unreadable."""
    path = Path(path)
    result = ReplayResult(path, size=os.path.getsize(path))
    explainer = explainer or Explainer()
    texts = Reassembler()
    seen = SeenDecisions()
    for msg in iter_log(path):
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            result.bad_packets += 1
            continue
        result.messages += 1
        result.good_bytes += TIMESTAMP_BYTES + len(msg.get_msgbuf())
        if mtype == "STATUSTEXT":
            whole = texts.add(msg)
            if whole is not None:
                result.texts.append(whole)
                closing = explainer.closing(whole.text) if whole.compid != STATION_COMPID else None
                if closing is not None:
                    result.closings.append((len(result.explanations), closing))
        elif is_extension(msg):
            try:
                explainer.note_extension(DecisionExtension.from_message(msg), (msg.get_srcSystem(), msg.get_srcComponent()))
            except ValueError:
                pass  # as live: a bad companion is ignored, its decision explained without it
        elif mtype == "DEBUG_FLOAT_ARRAY" and is_decision(msg) and seen.first_time(msg):  # as live: once each
            try:
                decision = Decision.from_message(msg)  # one decoder for live and replay: the same decisions refused
                result.explanations.append(explainer.explain(decision, (msg.get_srcSystem(), msg.get_srcComponent())))
            except ValueError as exc:
                result.invalid_decisions.append(f"{msg.get_srcSystem()}/{msg.get_srcComponent()}: {exc}")
    result.texts.extend(texts.flush())
    result.duplicate_decisions = seen.repeats
    return result


CSV_FIELDS = ["sysid", "compid", "time_usec", "task", "episode", "step", "action", "state", "north", "east",
              "range_m", "found", *Q_COLUMNS, *P_COLUMNS, *STEP_COLUMNS, *LOW_COLUMNS, *HIGH_COLUMNS, "range_sigma_learnt", *PAPER_COLUMNS, "method", "sigma",
              "seconds_per_move", "flagged", "claims", "belief", "degenerate", "short", "long"]


def write_csv(result: ReplayResult, path: str | Path) -> Path:
    """One row per decision: state, Q-values, probabilities and both texts."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        writer.writeheader()
        for e in result.explanations:
            row = e.as_row()
            row["state"] = " ".join(map(str, row["state"]))
            row["claims"] = claims_json(row)
            writer.writerow(row)
    return path


def summary(result: ReplayResult) -> dict[str, Any]:
    """The counts of a replay, for JSON and the closing line."""
    return {
        "log": str(result.path), "bytes": result.size, "messages": result.messages,
        "bad_bytes": result.bad_bytes, "bad_packets": result.bad_packets,
        "decisions": len(result.explanations), "invalid_decisions": len(result.invalid_decisions),
        "duplicate_decisions": result.duplicate_decisions,
        "statustexts": len(result.texts), "live_station_texts": len(result.station_texts()),
        "flagged": sum(e.flagged for e in result.explanations),
        "with_claims": sum(bool(e.claims) for e in result.explanations),
        "methods": sorted({e.method for e in result.explanations}),
        "live_match": result.live_match(),
    }


def write_json(result: ReplayResult, path: str | Path) -> Path:
    """Summary, every decision's record, and every reassembled STATUSTEXT in the log."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "summary": summary(result),
        "decisions": [e.as_row() for e in result.explanations],
        "invalid_decisions": result.invalid_decisions,
        "statustexts": [{"sysid": t.sysid, "compid": t.compid, "severity": t.severity, "text": t.text,
                         "complete": t.complete, "timestamp": t.timestamp} for t in result.texts],
    }
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path
