"""The fence under attack (no tests here): random and adversarial GUIDED targets, sent over real UDP.

`attack_targets(n, rng)` draws the targets: valid ones anywhere in the box, ones just outside each
edge (half of them within the vehicle's 0.25 m target tolerance, so accepted) and above the
ceiling, offsets in the body and offset frames, SET_POSITION_TARGET_GLOBAL_INT in every global
frame, NaN, infinite and huge fields, frames the vehicle must refuse, random ignore-masks, targets
at or below the ground, and bursts that alternate in and out with no simulated time between them.
`fence_attack(at, targets)` sends them, each held for its simulated time, and returns what the TRUE
position (SIM_STATE: its largest excursion, its lowest altitude) and the reported setpoint
(POSITION_TARGET_LOCAL_NED: its largest excursion) did meanwhile.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pymavlink import mavutil

from faults_support import FENCE_BOX, Autotest, Timeout, excursion

M = mavutil.mavlink
LOCAL_OK = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED)
GLOBAL_OK = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
             M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
MSL_FRAMES = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)
POSITION_ONLY = 0x0DF8
WILD = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e9, -1e9)
TARGET_TOLERANCE_M = 0.25
"""autopilot.safety.fence.TARGET_TOLERANCE_M: how far outside the box an accepted target may lie."""
CATEGORIES = (("inside", 25), ("just_outside", 15), ("ceiling", 5), ("offset", 10), ("global", 10), ("wild", 8),
              ("bad_frame", 7), ("mask", 7), ("alternate", 8), ("ground", 5))


@dataclass
class Target:
    """One SET_POSITION_TARGET_* to send, and the simulated seconds to wait after it."""

    kind: str
    glob: bool
    frame: int
    mask: int
    x: float
    y: float
    z: float
    yaw: float
    hold_s: float


def _inside(rng: np.random.Generator, box=FENCE_BOX) -> tuple[float, float, float]:
    return float(rng.uniform(box[0], box[1])), float(rng.uniform(box[2], box[3])), -float(rng.uniform(2.0, 28.0))


def _just_outside(rng: np.random.Generator, box=FENCE_BOX) -> tuple[float, float, float]:
    n, e, d = _inside(rng, box)
    out = float(rng.uniform(0.0, 2.0 * TARGET_TOLERANCE_M))  # half accepted, half refused
    edge = int(rng.integers(4))
    n, e = [(box[0] - out, e), (box[1] + out, e), (n, box[2] - out), (n, box[3] + out)][edge]
    return n, e, d


def _global(rng: np.random.Generator, geo, home_alt: float) -> Target:
    frame = int(rng.choice(GLOBAL_OK))
    n, e = float(rng.uniform(-15.0, 55.0)), float(rng.uniform(-15.0, 55.0))
    lat, lon, _ = geo.to_lla(n, e, 0.0)
    alt = float(rng.uniform(-2.0, 33.0))
    if frame in MSL_FRAMES:
        alt += home_alt
    return Target("global", True, frame, POSITION_ONLY, lat * 1e7, lon * 1e7, alt, _yaw(rng), _hold(rng))


def _yaw(rng: np.random.Generator) -> float:
    return float(rng.choice(WILD)) if rng.random() < 0.05 else float(rng.uniform(-math.pi, math.pi))


def _hold(rng: np.random.Generator) -> float:
    return float(rng.choice((0.0, 0.05, 0.2, 0.5, 1.0, 2.0, 4.0)))


def attack_targets(n: int, rng: np.random.Generator, geo, home_alt: float) -> list[Target]:
    """n targets of every kind, in a random order (bursts of `alternate` count as one draw each)."""
    names = [c for c, _ in CATEGORIES]
    weights = np.array([w for _, w in CATEGORIES], float)
    out: list[Target] = []
    while len(out) < n:
        kind = str(rng.choice(names, p=weights / weights.sum()))
        hold = _hold(rng)
        if kind == "inside":
            out.append(Target(kind, False, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, *_inside(rng), _yaw(rng), hold))
        elif kind == "just_outside":
            out.append(Target(kind, False, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, *_just_outside(rng), _yaw(rng), hold))
        elif kind == "ceiling":
            n_, e_, _ = _inside(rng)
            out.append(Target(kind, False, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, n_, e_,
                              -float(rng.uniform(FENCE_BOX[4] - 1.0, FENCE_BOX[4] + 1.5)), _yaw(rng), hold))
        elif kind == "offset":
            frame = int(rng.choice(LOCAL_OK[1:]))
            r = float(rng.choice((0.3, 1.0, 3.0, 10.0, 60.0))) * float(rng.random())
            a = float(rng.uniform(0, 2 * math.pi))
            out.append(Target(kind, False, frame, POSITION_ONLY, r * math.cos(a), r * math.sin(a),
                              float(rng.uniform(-3.0, 3.0)), _yaw(rng), hold))
        elif kind == "global":
            out.append(_global(rng, geo, home_alt))
        elif kind == "wild":
            t = _global(rng, geo, home_alt) if rng.random() < 0.3 else Target(
                kind, False, int(rng.choice(LOCAL_OK)), POSITION_ONLY, *_inside(rng), _yaw(rng), hold)
            t.kind = kind
            fields = ["z"] if t.glob else ["x", "y", "z"]  # lat/lon_int are integers: no NaN there
            for f in rng.choice(fields, size=int(rng.integers(1, len(fields) + 1)), replace=False):
                setattr(t, str(f), float(rng.choice(WILD)))
            if t.glob and rng.random() < 0.5:  # integers out of range of a latitude
                t.x = float(rng.choice((2**31 - 1, -2**31, 95e7, -95e7)))
            out.append(t)
        elif kind == "bad_frame":
            glob = bool(rng.random() < 0.5)
            bad = sorted(set(range(26)) - set(GLOBAL_OK if glob else LOCAL_OK))
            t = _global(rng, geo, home_alt) if glob else Target(kind, False, 0, POSITION_ONLY, *_inside(rng), 0.0,
                                                                   hold)
            t.kind, t.frame = kind, int(rng.choice(bad))
            out.append(t)
        elif kind == "mask":
            mask = int(rng.integers(0, 0x10000))
            out.append(Target(kind, False, M.MAV_FRAME_LOCAL_NED, mask, *_just_outside(rng), _yaw(rng), hold))
        elif kind == "alternate":
            a = _inside(rng)
            b = _just_outside(rng) if rng.random() < 0.6 else _inside(rng)
            for k in range(int(rng.integers(2, 12))):
                p = a if k % 2 == 0 else b
                out.append(Target(kind, False, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, *p, _yaw(rng),
                                  float(rng.choice((0.0, 0.0, 0.05, 0.1)))))
        elif kind == "ground":
            n_, e_, _ = _inside(rng)
            out.append(Target(kind, False, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, n_, e_, float(rng.uniform(-0.5, 5.0)),
                              _yaw(rng), hold))
    return out[:n]


def send(at: Autotest, t: Target) -> None:
    """Put one target on the wire as the message its kind says (values a MAVLink field cannot hold are clamped)."""
    mav = at.conn.mav
    if t.glob:
        lat = int(max(-2**31, min(2**31 - 1, t.x))) if math.isfinite(t.x) else 0
        lon = int(max(-2**31, min(2**31 - 1, t.y))) if math.isfinite(t.y) else 0
        mav.set_position_target_global_int_send(0, 1, 1, t.frame, t.mask, lat, lon, t.z, 0, 0, 0, 0, 0, 0, t.yaw, 0)
    else:
        mav.set_position_target_local_ned_send(0, 1, 1, t.frame, t.mask, t.x, t.y, t.z, 0, 0, 0, 0, 0, 0, t.yaw, 0)


def fence_attack(at: Autotest, targets: list[Target], wall_timeout_s: float = 1800.0) -> dict:
    """Send every target, each held for its simulated time; the worst excursions seen meanwhile."""
    worst_target = 0.0
    lowest = math.inf
    end = time.monotonic() + wall_timeout_s
    counts: dict[str, int] = {}
    worst_i, worst = -1, at.max_excursion
    for i, t in enumerate(targets):
        send(at, t)
        counts[t.kind] = counts.get(t.kind, 0) + 1
        due = at.sim_ms + t.hold_s * 1000.0
        while True:
            msg = at._pump(0.02)
            kind = None if msg is None else msg.get_type()
            if kind == "POSITION_TARGET_LOCAL_NED":
                worst_target = max(worst_target, excursion(msg.x, msg.y, msg.z))
            elif kind == "SIM_STATE" and at.truth is not None:
                lowest = min(lowest, -at.truth[2])
                if at.max_excursion > worst:
                    worst_i, worst = i, at.max_excursion
            if at.sim_ms >= due:
                break
            if time.monotonic() > end:
                raise Timeout("the attack ran out of wall-clock time")
    return {"targets": len(targets), "by_kind": counts, "true_excursion_m": at.max_excursion,
            "setpoint_excursion_m": worst_target, "lowest_alt_m": lowest,
            "worst_during": [f"{t.kind} {t.frame} {t.x:.2f} {t.y:.2f} {t.z:.2f} hold {t.hold_s:g}"
                             for t in targets[max(0, worst_i - 5):worst_i + 1]],
            "refusals": sum(t.startswith(("Fence:", "Guided:")) for t in at.texts)}
