"""Lockstep with the agent, end to end: repeated seeded flights of the Gymnasium flight environment are identical.

Each run starts its own vehicle held from boot (`xdrone vehicle --lockstep`, the
runner's boot hold), at --speedup max with the default sensor noise, and flies a seeded episode
through `xdrone/MailboxFlight-v0`. Every observation, reward and info, and the flown positions and
times themselves (floats, compared exactly), must repeat. The full campaign (50 runs, with the
pilot's decisions and the station's tlog) is bench/faults_determinism.py.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import learner  # noqa: F401  (registers xdrone/MailboxFlight-v0)
from lockstep_support import start_held_vehicle
from xdrone.scenario.processes import end_process, free_udp_port

pytestmark = pytest.mark.slow
RUNS = 3
STEPS = 5
MAILBOXES = ("--respawn", "--mailboxes", "20.5,23.5;5.5,5.5")


def seeded_flight(seed: int) -> list:
    """Everything one seeded episode shows: observations, rewards, infos, flown positions and times."""
    port = free_udp_port()
    proc = start_held_vehicle(port, *MAILBOXES)
    try:
        env = gym.make("xdrone/MailboxFlight-v0", connect=f"udpout:127.0.0.1:{port}", task="episodic",
                       obs_mode="history").unwrapped
        link = env.backend.link
        obs, info = env.reset(seed=seed)
        record = [(obs.tolist(), info, env.backend.position, link.state.time_s)]
        actions = np.random.default_rng(seed).integers(0, 4, STEPS)
        for action in actions:
            obs, reward, term, trunc, info = env.step(int(action))
            record.append((obs.tolist(), reward, term, trunc, info, env.backend.position, link.state.range_m,
                           link.state.time_s))
            if term or trunc:
                break
        assert link.lockstep.repeatable, "the pilot held the clock from the vehicle's boot, without a lapse"
        link.close()
        return record
    finally:
        end_process(proc, 10)


def test_repeated_seeded_flights_are_identical():
    runs = [seeded_flight(seed=7) for _ in range(RUNS)]
    assert len(runs[0]) > 1
    for other in runs[1:]:
        assert other == runs[0]


def test_work_given_to_the_move_runs_once_while_its_grant_flies_and_changes_nothing():
    def flight(with_work: bool) -> tuple[list, list]:
        port = free_udp_port()
        proc = start_held_vehicle(port, *MAILBOXES)
        ran: list = []
        try:
            env = gym.make("xdrone/MailboxFlight-v0", connect=f"udpout:127.0.0.1:{port}", task="episodic",
                           obs_mode="history").unwrapped
            link = env.backend.link
            env.reset(seed=3)
            record = []
            for action in (0, 2, 0):
                start = link.lockstep.clock_ms
                if with_work:
                    link.lockstep.during_move = lambda start=start: ran.append((start, link.lockstep.clock_ms))
                obs, reward, *_ = env.step(action)
                assert link.lockstep.during_move is None, "the work is taken by the move's grant"
                record.append((obs.tolist(), reward, env.backend.position, link.state.time_s, link.lockstep.clock_ms))
            link.close()
            return record, ran
        finally:
            end_process(proc, 10)

    plain, _ = flight(False)
    worked, ran = flight(True)
    assert worked == plain, "the work inside the grant changes no observation, position or time"
    assert len(ran) == 3
    for (start, during), step in zip(ran, worked):
        assert during == start < step[-1], "the work ran after the grant was sent, before its answer was taken"
