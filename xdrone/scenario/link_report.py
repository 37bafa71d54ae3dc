"""What a mission's links lost and what the vehicle executed: decisions accounted for, moves executed twice.

Decisions: every decision the pilot made (its flight log) is either in the station's tlog or
counted as lost; with the onboard view the lost ones are split into lost before the vehicle
(pilot -> vehicle) and after it (vehicle -> station).

Moves: the pilot commands one GUIDED target per accepted move (the centre of the next cell; a
settled move ends within the arrival tolerance of it, so the flight log gives it back) and one
per episode start. The onboard view saw the vehicle's setpoint change; aligned in order with
the commanded targets, a change the pilot did not command at that point is unexpected, and one
that returns to an earlier commanded target is a move executed twice (a stale resend or a
duplicate arriving after the next target).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from flightsim.world import WorldConfig
from protocol.actions import MOVES

LOOKAHEAD = 3
"""Commanded targets the alignment may skip (setpoints the onboard view did not sample)."""
SAME_M = 0.05
"""A setpoint within this of a commanded target is that target."""


def decision_accounting(flown_steps: list[dict], tlog_steps: list[int], vehicle_steps: set[int] | None) -> dict:
    """Flown decisions (0-based steps) against those in the tlog, and (if known) those the vehicle routed."""
    # The flight log lists every flown step in order from the first decision, so a record's index is its step
    # number (docs/steps.md), whichever way the log's own "step" field counts.
    flown = list(range(len(flown_steps)))
    flown_set, in_tlog = set(flown), set(tlog_steps)
    lost = sorted(flown_set - in_tlog)
    out = {"flown": len(flown), "in_tlog": len(flown_set & in_tlog), "lost": len(lost), "lost_steps": lost[:100],
           "duplicated_in_tlog": len(tlog_steps) - len(in_tlog), "not_flown_in_tlog": len(in_tlog - flown_set)}
    if vehicle_steps is not None:
        out["lost_before_vehicle"] = sum(1 for k in lost if k not in vehicle_steps)
        out["lost_after_vehicle"] = sum(1 for k in lost if k in vehicle_steps)
    out["accounted"] = out["in_tlog"] + out["lost"] == out["flown"] and out["not_flown_in_tlog"] == 0
    return out


def commanded_targets(flown_steps: list[dict], cell: float | None = None) -> list[tuple[float, float]]:
    """The (north, east) targets the pilot commanded, in order: each episode's start cell, then each accepted move."""
    cell = cell or WorldConfig().cell

    def centre(north: float, east: float) -> tuple[float, float]:
        return ((math.floor(north / cell) + 0.5) * cell, (math.floor(east / cell) + 0.5) * cell)

    out: list[tuple[float, float]] = []
    episode = None
    for rec in flown_steps:
        n, e = centre(rec["north"], rec["east"])
        if rec["episode"] != episode:
            episode = rec["episode"]
            dn, de = (0, 0) if rec["refused"] else MOVES[rec["action"]]
            out.append((n - dn * cell, e - de * cell))  # the start cell the first move left from
        if not rec["refused"]:
            out.append((n, e))
    return out


@dataclass
class MoveCheck:
    """The alignment of the vehicle's setpoint changes with the commanded targets."""

    commanded: int = 0
    changes: int = 0
    executed_twice: list[dict] = field(default_factory=list)
    unexpected: list[dict] = field(default_factory=list)
    missing: int = 0

    def as_dict(self) -> dict:
        """JSON-ready."""
        return {"commanded_targets": self.commanded, "setpoint_changes": self.changes,
                "moves_executed_twice": len(self.executed_twice), "unexpected_targets": len(self.unexpected),
                "missing_targets": self.missing, "examples": (self.executed_twice + self.unexpected)[:10]}


def check_moves(commanded: list[tuple[float, float]], changes: list) -> MoveCheck:
    """Align the vehicle's setpoint changes (objects with time_s, north, east) with the commanded targets."""
    result = MoveCheck(commanded=len(commanded), changes=len(changes))

    def near(a, b) -> bool:
        return math.hypot(a[0] - b[0], a[1] - b[1]) <= SAME_M

    i = 0
    for c in changes:
        here = (c.north, c.east)
        j = next((k for k in range(i, min(i + LOOKAHEAD + 1, len(commanded))) if near(here, commanded[k])), None)
        if j is not None:
            result.missing += j - i
            i = j + 1
            continue
        if i == 0 or i >= len(commanded):
            continue  # the take-off's setpoint before the first target; landing after the last
        record = {"time_s": round(c.time_s, 2), "north": round(c.north, 2), "east": round(c.east, 2),
                  "after_target": [round(v, 2) for v in commanded[i - 1]]}
        if any(near(here, t) for t in commanded[:i]):
            result.executed_twice.append(record)
        else:
            result.unexpected.append(record)
    result.missing += len(commanded) - i
    return result


def link_counts(relays: dict[str, dict]) -> dict[str, dict]:
    """What each faulted link carried, per direction: datagrams sent into it, lost on it, received at its far end.

    `relays` are the relays' stats (linkfaults.engine.Relay.stats); "to_vehicle" is what the client (pilot,
    station, monitor) sent the vehicle, "from_vehicle" what the vehicle sent it.
    """
    out: dict[str, dict] = {}
    for name, stats in relays.items():
        dirs = stats.get("directions", {})
        row = {}
        for key, direction in (("to_vehicle", "forward"), ("from_vehicle", "back")):
            d = dirs.get(direction, {})
            sent, lost = int(d.get("in", 0)), int(d.get("dropped", 0))
            row[key] = {"sent": sent, "lost": lost, "received": int(d.get("out", 0)),
                        "lost_share": round(lost / sent, 3) if sent else 0.0}
        out[name] = row
    return out


def delivery_accounting(decisions: dict, delivery: dict, tlog_steps: set[int]) -> dict:
    """How the flown decisions got to the station's log: sent once, resent (recovered when then in the log), lost.

    `delivery` is the flight log's record of the pilot's outbox (learner/flight/outbox.py); a log without one
    (a pilot that sent each decision once) resent nothing.
    """
    resent = set(delivery.get("resent_steps", ())) | set(delivery.get("requested_steps", ()))
    flown = range(decisions["flown"])
    recovered = sorted(k for k in flown if k in resent and k in tlog_steps)
    return {"resends": int(delivery.get("resends", 0)), "answered_requests": int(delivery.get("requested", 0)),
            "recovered": len(recovered), "recovered_steps": recovered[:100],
            "unacknowledged": len(delivery.get("unacknowledged_steps", ())),
            "ack_wait_s": float(delivery.get("wait_s", 0.0)), "round_trip_s": delivery.get("round_trip_s")}
