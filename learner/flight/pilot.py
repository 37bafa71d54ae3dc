"""The pilot: a trained DQN flying the mailbox search through a MAVLink vehicle.

Each decision is published as a DEBUG_FLOAT_ARRAY (layout in docs/interfaces.md, codec in
`protocol.decision`) as its move starts, so every listener and the telemetry log has what it
needs to explain it. Holding the vehicle's clock, the pilot sends the move's grant first and
computes the decision's carried estimate while the vehicle simulates the move (the decision
follows the grant on the wire); without lockstep the decision goes out before the move. The
pilot's own record of a step is that same decision plus what the move did.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from flightsim.world import WorldConfig
from learner.estimates.decision_estimates import EstimateSource
from learner.flight.backend import FlightBackend, FlightSettings
from learner.flight.ending import (EPISODES, FINDS, STEP_BUDGET, STEP_LIMIT, budget_sentence, end_line,
                                   takeover_cause, takeover_sentence)
from learner.flight.outbox import DecisionOutbox
from learner.flight.horizon import RESERVE_PARAMS, BatteryReserve, Horizon, MoveCosts, battery_steps_left, horizon
from learner.flight.world import FlightWorld
from learner.task.observation import discretise
from learner.policy import q_values
from learner.estimates.rollouts import Drones
from learner.task.search_env import EPISODE_LIMIT, MailboxSearchEnv
from mavclient.errors import ModeTakenOver
from mavclient.params import read_params, send_text
from mavclient.vehicle_link import VehicleLink, VehicleState
from protocol.actions import MOVES
from protocol.decision import Decision, Estimates, state_fields
from protocol.mailbox_posterior import RANGE_SIGMA_M
from protocol.state import OBS_MODES, check_mode
from protocol.tasks import TASKS, check_task


@dataclass
class FlightGoal:
    """When the flight ends: episodic episodes, or non-episodic steps / finds."""

    episodes: int = 1
    steps: int | None = None
    finds: int | None = None
    land: bool = True
    step_budget: int | None = None
    """The mission's step budget: the search ends there, and success is judged within it (the estimates' horizon)."""


def make_decision(env: MailboxSearchEnv, q: np.ndarray, vehicle: VehicleState, step: int, episode: int,
                  found: int, estimates: Estimates | None = None, sigma: float = 0.0, moves: int = 0,
                  moves_failed: int = 0, limit: Horizon | None = None, seconds_per_move: float = 0.0) -> Decision:
    """The greedy decision at the environment's current observation, with the vehicle's position and time."""
    limit = limit or Horizon(0)
    return Decision(step=step, action=int(q.argmax()), q=tuple(float(v) for v in q), r_max=env.r_max,
                    task=TASKS.index(env.task), sigma=sigma, episode=episode, obs_mode=OBS_MODES.index(env.obs_mode),
                    **state_fields(env.builder.discrete), north=vehicle.north, east=vehicle.east, range_m=vehicle.range_m, found=found,
                    time_usec=int(vehicle.time_s * 1e6), estimates=estimates or Estimates(), moves=moves,
                    moves_failed=moves_failed, seconds_per_move=seconds_per_move, steps_left=limit.steps_left,
                    budget_limited=limit.budget_limited, battery_limited=limit.battery_limited)


@dataclass
class MoveFailures:
    """The flight's sigma: the share of moves that did not end in the intended cell.

    Counted: drift or a timeout that left the drone in another cell, and refusals of targets
    inside the square (the fence margin, a busy vehicle). Not counted: a refused attempt to leave
    the square, which the grid world refuses too and the agent's model of the world already has.
    """

    moves: int = 0
    failed: int = 0

    @property
    def sigma(self) -> float:
        """failed / moves (0 before the first move)."""
        return self.failed / self.moves if self.moves else 0.0

    def record(self, config: WorldConfig, before: tuple[int, int], action: int, refused: bool,
               after: tuple[float, float]) -> bool | None:
        """Count one flown move; whether it failed (None: a refused attempt to leave the square, not counted)."""
        dn, de = MOVES[action]
        target = (before[0] + dn, before[1] + de)
        inside = 0 <= target[0] < config.cells and 0 <= target[1] < config.cells
        if not inside:
            return None
        self.moves += 1
        x, y, _ = discretise(config, after[0], after[1], 0.0)
        failed = refused or (x, y) != target
        self.failed += int(failed)
        return failed


def flight_estimates(source: EstimateSource, env: MailboxSearchEnv, obs: np.ndarray, readings: list,
                     steps_left: int, sigma: float, world: FlightWorld | None = None) -> Estimates:
    """The carried estimates at the current state of a flight (readings since the episode began or the last find).

    With `world`, the range noise, move failures and posterior error are the ones the flight learned and their
    uncertainty widens the spread; without, the measured failure share, an exact sensor and `RANGE_SIGMA_M`.
    """
    return estimate_job(source, env, obs, readings, steps_left, sigma, world)()


def estimate_job(source: EstimateSource, env: MailboxSearchEnv, obs: np.ndarray, readings: list,
                 steps_left: int, sigma: float, world: FlightWorld | None = None) -> Callable[[], Estimates]:
    """`flight_estimates` of the state now, computed when called: the agent's state and the readings are taken now,
    so the move may fly meanwhile (the world learner must not change before the call)."""
    drones = Drones.at(env.builder.discrete, readings[-1][2], *env.builder.belief_filter())  # copies
    history, obs = list(readings), np.array(obs)
    if world is not None:
        return lambda: world.estimates(source, drones, obs, history, steps_left)
    return lambda: source.compute(obs[None], drones, [np.array(history)], np.array([steps_left]), sigma=sigma,
                                  range_sigma=RANGE_SIGMA_M)[0]


@dataclass
class StepRecord:
    """One flown step: the decision as sent, and what its move did (position, range and time after it)."""

    decision: Decision
    reward: float
    refused: bool
    found: bool
    north: float
    east: float
    range_m: float
    time_s: float
    belief_noise: float | None = None
    """The range noise the agent's likelihood belief weighed the readings with at the decision (None: no belief)."""

    @property
    def step(self) -> int:
        """The decision's step number, from 0 (docs/steps.md: one numbering for every output)."""
        return self.decision.step

    @property
    def episode(self) -> int:
        """Episode of the decision."""
        return self.decision.episode

    @property
    def action(self) -> int:
        """The action flown."""
        return self.decision.action

    def as_dict(self) -> dict:
        """Plain dict for the flight log's JSON."""
        d = self.decision
        return {"step": self.step, "episode": d.episode, "action": d.action, "q": list(d.q), "north": self.north,
                "east": self.east, "range_m": self.range_m, "reward": self.reward, "refused": self.refused,
                "found": self.found, "time_s": self.time_s, "belief_noise": self.belief_noise}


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
    lockstep: dict = field(default_factory=dict)
    """How the clock was held: active, repeatable (held from the vehicle's boot, never lapsed), grants, resends, lapses,
    the longest wall-clock hold between two grants, and the wall seconds of decision estimates computed while the
    vehicle simulated their moves."""
    error: str = ""
    """Why the flight ended early ("" when it reached its goal): a partial log keeps the steps flown until then."""
    ended_by: str = ""
    """What ended the search: "episodes", "step limit", "finds", "step budget", "battery failsafe", "GCS failsafe",
    "EKF failsafe", "fence breach", "mode change to X by the operator" ("error" when the pilot failed)."""
    end_line: str = ""
    """The line the pilot printed and sent to the station when the budget or the vehicle ended the search."""
    interrupted_step: int | None = None
    """The decision sent whose move the vehicle's takeover cut short (in the telemetry log, never flown)."""
    seconds_per_move: float = 0.0
    mah_per_move: float = float("nan")
    """Mean simulated seconds and consumed mAh per move flown (NaN: the vehicle did not report its battery)."""
    learned: dict = field(default_factory=dict)
    """The world the flight learned (`FlightWorld.as_dict`): range_sigma, move_failures, seconds_per_move as
    [value, low, high] (80 % intervals), and the estimate's arguments (sigma, range_noise, range_sigma)."""
    estimate_timing: dict = field(default_factory=dict)
    """Wall-clock seconds per decision spent on the carried estimates, per part."""
    delivery: dict = field(default_factory=dict)
    """How the decisions reached the station (`learner.flight.outbox.DecisionOutbox.as_dict`)."""

    def as_dict(self) -> dict:
        """Plain dict for JSON."""
        return {"task": self.task, "obs_mode": self.obs_mode, "steps": [rec.as_dict() for rec in self.steps],
                "episodes": self.episodes, "finds": self.finds, "refusals": list(self.refusals),
                "found_steps": list(self.found_steps), "lockstep": dict(self.lockstep), "error": self.error,
                "ended_by": self.ended_by, "end_line": self.end_line, "interrupted_step": self.interrupted_step,
                "seconds_per_move": round(self.seconds_per_move, 3),
                "mah_per_move": None if self.mah_per_move != self.mah_per_move else round(self.mah_per_move, 3),
                "learned": dict(self.learned), "estimate_timing": dict(self.estimate_timing),
                "delivery": dict(self.delivery)}

    def save(self, path: Path) -> None:
        """Write the log as JSON."""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.as_dict()))


def fly(model, connect: str, task: str, obs_mode: str, goal: FlightGoal, settings: FlightSettings | None = None,
        seed: int = 0, world: WorldConfig | None = None, on_step: Callable[[StepRecord], None] | None = None,
        wall_timeout_s: float = 30.0, estimates: EstimateSource | None = None, lockstep: bool = True,
        signing_key: bytes | None = None, log: FlightLog | None = None) -> FlightLog:
    """Connect, take off, and search until the goal is met; then land.

    `log`: a FlightLog to fill in (the caller's, so that the steps flown survive an error).
    With an `EstimateSource`, every decision carries the success estimates that need the model.
    With `lockstep` the pilot holds the vehicle's clock while it decides (mavclient/lockstep_client.py);
    with `signing_key` every message is signed and only signed ones are taken (MAVLink 2 signing).
    When the vehicle leaves GUIDED (a failsafe, an operator), or the step budget is spent, the search ends
    there: `log.ended_by` says why and `log.end_line` is the line sent to the station as STATUSTEXT (NOTICE).
    """
    check_task(task)
    check_mode(obs_mode)
    link = VehicleLink(connect, wall_timeout_s=wall_timeout_s, lockstep=lockstep, signing_key=signing_key)
    try:
        backend = FlightBackend(link, world or WorldConfig(respawn=True), settings)
        env = MailboxSearchEnv(backend, task, obs_mode)
        log = log if log is not None else FlightLog(task, obs_mode)
        search = Search(model, link, env, log, goal, estimates, on_step)
        taken = False
        try:
            log.ended_by = search.run(seed)
            if log.ended_by == STEP_BUDGET:
                log.end_line = end_line(search.step, budget_sentence(goal.step_budget or 0))
        except ModeTakenOver as exc:  # the vehicle took the flight: a search it ended, not a pilot's failure
            taken = True
            log.interrupted_step = search.pending
            log.ended_by = takeover_cause(exc)
            log.end_line = end_line(search.step, takeover_sentence(log.ended_by, exc.mode_name))
        log.refusals = list(backend.refusals)
        log.seconds_per_move, log.mah_per_move = search.costs.seconds_per_move, search.costs.mah_per_move
        log.learned, log.estimate_timing = search.world.as_dict(), search.world.timing(estimates)
        log.delivery = search.outbox.as_dict()
        if log.end_line:
            send_text(link, log.end_line)
        if goal.land and not taken:
            link.land()  # after a takeover the vehicle flies its failsafe (RTL, LAND): the pilot does not interfere
        ls = link.lockstep
        log.lockstep = {"active": ls.active, "repeatable": ls.repeatable, "grants": ls.grants,
                        "resends": ls.resends, "lapses": ls.lapses, "longest_hold_s": round(ls.longest_hold_s, 3),
                        "estimates_in_moves_s": round(ls.work_s, 3)}
        return log
    finally:
        link.close()


class Publication:
    """A decision's publication: its estimate computed, then the decision sent; once, whenever first called."""

    def __init__(self, search: Search, decision: Decision, job: Callable[[], Estimates] | None) -> None:
        self.search, self.decision, self.job = search, decision, job
        self.done = False

    def __call__(self) -> None:
        if self.done:
            return
        self.done = True
        search, extension = self.search, None
        if self.job is not None:
            self.decision = dataclasses.replace(self.decision, estimates=self.job())
            extension = search.world.extension(self.decision.step, self.decision.episode, search.estimates)
        search.outbox.send(self.decision, extension)


class Search:
    """The search loop of one flight: decide, publish, fly, record, until the goal, the budget or a takeover."""

    def __init__(self, model, link: VehicleLink, env: MailboxSearchEnv, log: FlightLog, goal: FlightGoal,
                 estimates: EstimateSource | None, on_step: Callable[[StepRecord], None] | None) -> None:
        self.model, self.link, self.env, self.log, self.goal = model, link, env, log, goal
        self.estimates, self.on_step = estimates, on_step
        self.step = self.episode_step = 0
        self.pending: int | None = None
        """The step of the decision sent whose move is not flown yet."""
        self.failures = MoveFailures()
        self.costs = MoveCosts()
        self.reserve = BatteryReserve()
        self.readings: list[tuple[float, float, float]] = []
        self.world = FlightWorld(env.backend.config)
        self.outbox = DecisionOutbox(link)

    def horizon(self) -> Horizon:
        """The steps the search may still take: the episode's, the budget's and the battery's, whichever is least."""
        # non-episodic: success is the next find within EPISODE_LIMIT steps
        episode_left = EPISODE_LIMIT - self.episode_step if self.env.task == "episodic" else EPISODE_LIMIT
        budget = self.goal.step_budget
        return horizon(episode_left, budget - self.step if budget else None,
                       battery_steps_left(self.reserve, self.link.state.battery_consumed_mah, self.costs))

    def reset(self, seed: int) -> np.ndarray:
        """A new episode's first observation; the belief weighs readings by their likelihood (`GaussianFilter`) with
        the range noise learnt so far, since a flown sensor's noise is not known beforehand."""
        if self.env.obs_mode == "belief":
            self.env.builder.range_sigma = self.world.weigh_noise()
        return self.env.reset(seed=seed)[0]

    def run(self, seed: int) -> str:
        """Fly until the search ends; returns what ended it (ModeTakenOver when the vehicle took the flight)."""
        link, env, log, goal, task = self.link, self.env, self.log, self.goal, self.env.task
        obs = self.reset(seed)
        self.reserve = BatteryReserve.from_params(read_params(link, RESERVE_PARAMS))
        readings, failures = self.readings, self.failures
        while True:
            link.check_guided()  # an operator or a failsafe may have taken the vehicle while it hovered
            s = link.state
            readings.append((s.north, s.east, s.range_m))
            self.world.reading(s.north, s.east, s.range_m)
            # The posterior costs cells x readings per decision: a search that never finds would
            # grow it without bound (the soak, docs/faults/soak.md); the last horizon's readings
            # already pin the mailbox down.
            del readings[:-EPISODE_LIMIT]
            if env.obs_mode == "belief":  # the readings weighed with the noise learnt so far, these included
                obs = env.builder.weigh_with(self.world.weigh_noise())
            limit = self.horizon()
            cell = (env.builder.discrete.x, env.builder.discrete.y)
            decision = make_decision(env, q_values(self.model, obs[None])[0], s, self.step, log.episodes, log.finds,
                                     None, failures.sigma, failures.moves, failures.failed, limit,
                                     self.costs.seconds_per_move)
            publish = Publication(self, decision, None if self.estimates is None else estimate_job(
                self.estimates, env, obs, readings, limit.steps_left, failures.sigma, self.world))
            if publish.job is not None and link.in_lockstep:
                link.lockstep.during_move = publish  # computed and sent while the vehicle simulates the move
            else:
                publish()
            self.pending = decision.step
            before_s, before_mah = s.time_s, s.battery_consumed_mah
            try:
                obs, reward, terminated, truncated, info = env.step(decision.action)
            finally:
                link.lockstep.during_move = None
                publish()  # (once: a refused move flies no grant; a takeover mid-move still sends what was flown)
            decision = publish.decision
            self.pending = None
            self.outbox.settle()
            self.step += 1
            self.episode_step += 1
            s = link.state
            self.costs.record(s.time_s - before_s, s.battery_consumed_mah - before_mah)
            failed = failures.record(env.backend.config, cell, decision.action, info["refused"], (s.north, s.east))
            if failed is not None:
                self.world.move(failed, s.time_s - before_s)
            if info["found"]:
                readings.clear()  # a new mailbox: the earlier ranges were to the old one
                self.world.found(s.north, s.east)
            rec = StepRecord(decision, reward, info["refused"], info["found"], s.north, s.east, s.range_m, s.time_s,
                             self.world.belief_noise)
            log.steps.append(rec)
            if info["found"]:
                log.finds += 1
                log.found_steps.append(decision.step)
            if self.on_step:
                self.on_step(rec)
            if terminated or truncated:
                log.episodes += 1
                self.episode_step = 0
                if task == "episodic" and log.episodes >= goal.episodes:
                    return EPISODES
                readings.clear()
                self.world.new_episode()
                obs = self.reset(seed + log.episodes)
            if goal.step_budget is not None and self.step >= goal.step_budget:
                return STEP_BUDGET
            if goal.steps is not None and self.step >= goal.steps:
                return STEP_LIMIT
            if goal.finds is not None and log.finds >= goal.finds:
                return FINDS
