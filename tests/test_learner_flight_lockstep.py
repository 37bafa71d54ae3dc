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
