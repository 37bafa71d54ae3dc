"""The pilot: a trained DQN flying the mailbox search through a MAVLink vehicle.

Each decision is published as a DEBUG_FLOAT_ARRAY (layout in docs/interfaces.md, codec in
`introspection.decision`) before the move is flown, so every listener and the telemetry log has
what it needs to explain it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

from introspection.decision import Decision
from learner.flight_backend import FlightBackend, FlightSettings
from learner.observation import OBS_MODES, check_mode
from learner.probes import q_values
from learner.search_env import TASKS, MailboxSearchEnv, check_task
from learner.vehicle_link import VehicleLink
from flightsim.world import WorldConfig


@dataclass
class FlightGoal:
    """When the flight ends: episodic episodes, or non-episodic steps / finds."""

    episodes: int = 1
    steps: int | None = None
    finds: int | None = None
    land: bool = True


@dataclass
class StepRecord:
    """One flown step."""

    step: int
    episode: int
    action: int
    q: list[float]
    north: float
    east: float
    range_m: float
    reward: float
    refused: bool
    found: bool
    time_s: float


@dataclass
class FlightLog:
    """Everything the pilot did."""

    task: str
    obs_mode: str
    steps: list[StepRecord] = field(default_factory=list)
    episodes: int = 0
    finds: int = 0
    refusals: list[str] = field(default_factory=list)
    found_steps: list[int] = field(default_factory=list)
    """Step number within its episode at which each find happened."""

    def as_dict(self) -> dict:
        """Plain dict for JSON."""
        return asdict(self)

    def save(self, path: Path) -> None:
        """Write the log as JSON."""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.as_dict()))


def fly(model, connect: str, task: str, obs_mode: str, goal: FlightGoal, settings: FlightSettings | None = None,
        seed: int = 0, world: WorldConfig | None = None, on_step: Callable[[StepRecord], None] | None = None,
        wall_timeout_s: float = 30.0) -> FlightLog:
    """Connect, take off, and search until the goal is met; then land."""
    check_task(task)
    check_mode(obs_mode)
    link = VehicleLink(connect, wall_timeout_s=wall_timeout_s)
    try:
        backend = FlightBackend(link, world or WorldConfig(respawn=True), settings)
        env = MailboxSearchEnv(backend, task, obs_mode)
        log = FlightLog(task, obs_mode)
        obs, _ = env.reset(seed=seed)
        step = episode_step = 0
        while True:
            q = q_values(model, obs[None])[0]
            action = int(q.argmax())
            d = env.builder.discrete
            s = link.state
            Decision(step=step, action=action, q=tuple(float(v) for v in q), r_max=env.r_max,
                     task=TASKS.index(task), episode=log.episodes, obs_mode=OBS_MODES.index(obs_mode),
                     x_cell=d.x, y_cell=d.y, distance_bin=d.d, last_change=d.delta, prev_action=d.prev_action,
                     north=s.north, east=s.east, range_m=s.range_m, found=log.finds,
                     time_usec=int(s.time_s * 1e6)).send(link.mav)
            obs, reward, terminated, truncated, info = env.step(action)
            step += 1
            episode_step += 1
            rec = StepRecord(step, log.episodes, action, [float(v) for v in q], s.north, s.east, s.range_m,
                             reward, info["refused"], info["found"], s.time_s)
            log.steps.append(rec)
            if info["found"]:
                log.finds += 1
                log.found_steps.append(episode_step)
            if on_step:
                on_step(rec)
            if terminated or truncated:
                log.episodes += 1
                episode_step = 0
                if task == "episodic" and log.episodes >= goal.episodes:
                    break
                obs, _ = env.reset(seed=seed + log.episodes)
            if goal.steps is not None and step >= goal.steps:
                break
            if goal.finds is not None and log.finds >= goal.finds:
                break
        log.refusals = list(backend.refusals)
        if goal.land:
            link.land()
        return log
    finally:
        link.close()
