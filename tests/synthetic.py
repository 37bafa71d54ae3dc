"""Synthetic decisions and telemetry logs, for tests and benchmarks of the station and the replay (not product code).

A greedy agent walks the grid towards a random mailbox with Q-values shaped like a trained
DQN's (the discounted terminal reward, plus noise); a vehicle (sysid 1) adds telemetry around
each decision. No torch, no simulator: only the MAVLink traffic a real flight would produce.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from introspection.explainer import Explainer
from introspection.station import explanation_messages
from protocol.actions import MOVES
from protocol.decision import Decision
from protocol.mavlink import (PILOT_COMPID, PILOT_SYSID, STATION_COMPID, STATION_SYSID, VEHICLE_COMPID,
                              VEHICLE_SYSID, mavlink)
from protocol.statustext import TextIds


def decisions(n: int, seed: int = 0, size: int = 40, r_max: float = 100.0, task: int = 0,
              equal_q: bool = False) -> Iterator[Decision]:
    """`n` decisions of a greedy agent searching a `size` x `size` grid (paper observation mode)."""
    rng = np.random.default_rng(seed)
    x, y = int(rng.integers(size)), int(rng.integers(size))
    box = (int(rng.integers(size)), int(rng.integers(size)))
    found = episode = step = 0
    for _ in range(n):
        q = []
        for dx, dy in MOVES:
            nx, ny = x + dx, y + dy
            if not (0 <= nx < size and 0 <= ny < size):
                q.append(-100.0)
            else:
                q.append(r_max * 0.99 ** (abs(nx - box[0]) + abs(ny - box[1])) + float(rng.normal(0, 0.5)))
        if equal_q:
            q = [7.25] * 4
        action = int(np.argmax(q)) if rng.random() > 0.1 else int(rng.integers(4))
        rng_m = math.hypot(x - box[0], y - box[1])
        yield Decision(step=step, action=action, q=tuple(q), r_max=r_max, task=task, episode=episode,
                       x_cell=x, y_cell=y, distance_bin=int(rng_m), north=x + 0.5, east=y + 0.5,
                       range_m=rng_m, found=found, time_usec=step * 1_000_000)
        dx, dy = MOVES[action]
        if 0 <= x + dx < size and 0 <= y + dy < size:
            x, y = x + dx, y + dy
        step += 1
        if (x, y) == box:
            found += 1
            box = (int(rng.integers(size)), int(rng.integers(size)))
            if task == 0:
                episode += 1
                step = 0


def telemetry(mav: mavlink.MAVLink, d: Decision, k: int) -> list:
    """`k` vehicle messages around one decision (heartbeat, position, range, attitude ...)."""
    boot_ms = d.time_usec // 1000
    kinds = [
        lambda: mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                     mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                     4, mavlink.MAV_STATE_ACTIVE),
        lambda: mav.local_position_ned_encode(boot_ms, d.north, d.east, -5.0, 0.0, 0.0, 0.0),
        lambda: mav.distance_sensor_encode(boot_ms, 0, 5657, int(d.range_m * 100),
                                           mavlink.MAV_DISTANCE_SENSOR_UNKNOWN, d.found % 256,
                                           mavlink.MAV_SENSOR_ROTATION_NONE, 255),
        lambda: mav.attitude_encode(boot_ms, 0.01, -0.02, 1.5, 0.0, 0.0, 0.0),
        lambda: mav.global_position_int_encode(boot_ms, 515000000, -1000000, 5000, 5000, 0, 0, 0, 9000),
        lambda: mav.sys_status_encode(0, 0, 0, 500, 12000, -1, 90, 0, 0, 0, 0, 0, 0),
    ]
    return [kinds[i % len(kinds)]() for i in range(k)]


def write_log(path: str | Path, n_decisions: int, telemetry_per_decision: int = 6, seed: int = 0,
              start_usec: int = 1_700_000_000_000_000, with_station: bool = False, **kwargs) -> Path:
    """A .tlog of `n_decisions` decisions (from the pilot, 253/191) with vehicle telemetry (1/1) between them.

    with_station=True adds what a live station (252/190) sends after each decision, as its log holds.
    """
    vehicle = mavlink.MAVLink(None, srcSystem=VEHICLE_SYSID, srcComponent=VEHICLE_COMPID)
    pilot = mavlink.MAVLink(None, srcSystem=PILOT_SYSID, srcComponent=PILOT_COMPID)
    station = mavlink.MAVLink(None, srcSystem=STATION_SYSID, srcComponent=STATION_COMPID)
    explainer, text_ids = Explainer(), TextIds()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    usec = start_usec
    with open(path, "wb") as f:
        for d in decisions(n_decisions, seed=seed, **kwargs):
            for msg in telemetry(vehicle, d, telemetry_per_decision):
                usec += 1000
                f.write(struct.pack(">Q", usec) + msg.pack(vehicle))
            usec += 1000
            msg = d.encode(pilot)
            f.write(struct.pack(">Q", usec) + msg.pack(pilot))
            if with_station:
                wire = Decision.from_message(mavlink.MAVLink(None).parse_buffer(msg.get_msgbuf())[0])
                for out in explanation_messages(explainer.explain(wire, (PILOT_SYSID, PILOT_COMPID)), text_ids):
                    usec += 4
                    f.write(struct.pack(">Q", usec) + out.pack(station))
    return path
