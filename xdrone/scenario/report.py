"""The mission report: what was flown, what was explained, and the scenario's expectations checked."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from introspection.replay import iter_log, replay_log, summary, write_csv
from protocol.mavlink import VEHICLE_SYSID
from xdrone.scenario.file import Scenario
from xdrone.scenario.launcher import ScenarioRun
from xdrone.scenario.link_report import (check_moves, commanded_targets, decision_accounting, delivery_accounting,
                                        link_counts)


@dataclass
class Check:
    """One expectation of the scenario and whether the run met it."""

    name: str
    expected: object
    actual: object
    passed: bool


def fence_excursion(tlog: Path, size: float) -> tuple[float, list[str]]:
    """Largest distance (m) the vehicle's reported position went outside the square, and breach texts."""
    worst, breaches = 0.0, []
    for msg in iter_log(tlog):
        if msg.get_srcSystem() != VEHICLE_SYSID:
            continue
        t = msg.get_type()
        if t == "LOCAL_POSITION_NED":
            out = max(-msg.x, msg.x - size, -msg.y, msg.y - size, 0.0)
            worst = max(worst, out)
        elif t == "STATUSTEXT" and "breach" in msg.text.lower():
            breaches.append(msg.text)
    return worst, breaches


def build_report(s: Scenario, run: ScenarioRun) -> dict:
    """Collect the flight log, the replay of the tlog and the checks into one JSON-able dict."""
    flight = json.loads(run.flight_log.read_text()) if run.flight_log.exists() else {"steps": [], "finds": 0,
                                                                                       "found_steps": [], "refusals": []}
    replay = replay_log(run.tlog) if run.tlog.exists() else None
    rep_summary = summary(replay) if replay else {}
    # every decision's record (texts, estimates, claims, flag, belief), as `xdrone replay --csv` writes it
    decisions_csv = write_csv(replay, run.out / "decisions.csv") if replay else None
    explanations = len(replay.station_texts(sysid=s.station.sysid)) // 2 if replay else 0
    excursion, breaches = fence_excursion(run.tlog, s.world.size) if run.tlog.exists() else (math.nan, [])
    checks: list[Check] = [Check("pilot finished", 0, run.pilot_code, run.pilot_code == 0)]
    if run.child_failure:
        checks.append(Check("vehicle and station ran to the end", True, run.child_failure, False))
    e = s.expect
    found = found_steps(flight["steps"])
    if e.found_within_steps is not None:
        first = found[0] + 1 if found else None  # steps flown up to and including the finding move
        checks.append(Check("found within steps", e.found_within_steps, first,
                            first is not None and first <= e.found_within_steps))
    if e.min_finds is not None:
        checks.append(Check("min finds", e.min_finds, flight["finds"], flight["finds"] >= e.min_finds))
    if e.never_outside_fence:
        # Reported positions may wander a few centimetres past the border cell's edge while
        # settling; a real excursion is one beyond a quarter of a cell, or a breach message.
        ok = excursion <= 0.25 and not breaches
        checks.append(Check("never outside fence", "<= 0.25 m, no breach", {"excursion_m": round(excursion, 3),
                                                                             "breaches": breaches}, ok))
    if e.min_explanations is not None:
        checks.append(Check("min explanations", e.min_explanations, explanations, explanations >= e.min_explanations))
    if replay is not None and replay.station_texts():
        checks.append(Check("replay identical to live", True, replay.live_match(), bool(replay.live_match())))
    onboard = run.onboard
    decisions = decision_accounting(flight["steps"], [x.decision.step for x in replay.explanations] if replay else [],
                                    onboard.decisions if onboard is not None else None)
    tlog_steps = {x.decision.step for x in replay.explanations} if replay else set()
    interrupted_decision(decisions, flight.get("interrupted_step"), tlog_steps)
    decisions["delivery"] = delivery_accounting(decisions, flight.get("delivery") or {}, tlog_steps)
    moves = None
    if s.faults is not None:
        checks.append(Check("every decision in the tlog or counted as lost", True,
                            {k: decisions[k] for k in ("flown", "in_tlog", "lost")}, decisions["accounted"]))
    if onboard is not None and run.pilot_code == 0:
        moves = check_moves(commanded_targets(flight["steps"]), onboard.targets).as_dict()
        checks.append(Check("no move executed twice", 0, {k: moves[k] for k in ("moves_executed_twice",
                                                                               "unexpected_targets")},
                            moves["moves_executed_twice"] == 0 and moves["unexpected_targets"] == 0))
    if run.gps_dropout is not None:
        g = run.gps_dropout
        checks.append(Check("gps dropout injected", f"{g['duration_s']:g} s from take-off + {g['after_s']:g} s",
                            g["error"] or {"off_at_s": g["off_at_s"], "on_at_s": g["on_at_s"]}, g["done"]))
    return {
        "mission": s.mission.name, "file": str(s.path), "task": s.mission.task, "model": str(s.model_path),
        "passed": all(c.passed for c in checks), "checks": [asdict(c) for c in checks],
        "pilot_error": run.pilot_error, "child_failure": run.child_failure, "wall_time_s": round(run.wall_time_s, 2),
        "steps": len(flight["steps"]), "finds": flight["finds"], "found_steps": found,
        "ended_by": ended_by(flight, run), "end_line": flight.get("end_line", ""),
        "refused_moves": len(flight["refusals"]), "explanations": explanations,
        "monitor_texts_seen": len(run.monitor_texts), "fence_excursion_m": round(excursion, 3),
        "replay": rep_summary, "decisions": decisions, "lost_decisions": decisions["lost"], "moves": moves,
        "recovered_decisions": decisions["delivery"]["recovered"],
        "links": run.relays, "link_counts": link_counts(run.relays), "gps_dropout": run.gps_dropout,
        "artefacts": {"tlog": str(run.tlog), "flight_log": str(run.flight_log), "out": str(run.out),
                      "decisions_csv": str(decisions_csv) if decisions_csv else None},
    }


def found_steps(flown_steps: list[dict]) -> list[int]:
    """The step numbers (as the station, replay and `why` count them: from 0, docs/steps.md) of the decisions
    whose move found a mailbox; a flight log's records are its steps in order, so a record's index is its step."""
    return [k for k, rec in enumerate(flown_steps) if rec.get("found")]


def interrupted_decision(decisions: dict, step: int | None, tlog_steps: set[int]) -> None:
    """Account for the decision whose move the vehicle's takeover cut short: sent (so in the tlog), never flown."""
    decisions["interrupted"] = 0
    if step is None or step not in tlog_steps or decisions["not_flown_in_tlog"] < 1:
        return
    decisions["interrupted"] = 1
    decisions["not_flown_in_tlog"] -= 1
    decisions["accounted"] = (decisions["in_tlog"] + decisions["lost"] == decisions["flown"]
                              and decisions["not_flown_in_tlog"] == 0)


def ended_by(flight: dict, run: ScenarioRun) -> str:
    """What ended the search, as the pilot logged it ("error" when the pilot failed, "" when it never said)."""
    if flight.get("ended_by"):
        return flight["ended_by"]
    return "error" if run.pilot_code != 0 or run.child_failure else ""


def write_report(report: dict, path: Path) -> Path:
    """Write the report as JSON."""
    path.write_text(json.dumps(report, indent=2, default=str))
    return path
