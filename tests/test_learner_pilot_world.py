"""The pilot's learned world: its carried estimate uses the range noise, move failures and seconds per move it learned.

The fast tests feed `FlightWorld` readings with 1 m of noise and check the arguments the estimate
was computed with and the spread it carries; the slow one flies the shipped belief agent through
a vehicle whose range sensor has 1 m of noise and checks what the flight log says it learned.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flightsim.grid import GridWorld
from flightsim.world import WorldConfig
from learner.dqn.model_io import load_agent
from learner.estimates.decision_estimates import EstimateSource
from learner.estimates.rollouts import Drones
from learner.estimates.world_learning import combined_spread
from learner.flight.pilot import FlightLog, MoveFailures
from learner.flight.world import FlightWorld
from learner.task.search_env import MailboxSearchEnv
from protocol.mailbox_posterior import RANGE_SIGMA_M

MODEL = Path(__file__).resolve().parents[1] / "mission_files" / "models" / "episodic-belief"
MAILBOX = (31.5, 27.5)


@pytest.fixture(scope="module")
def agent():
    return load_agent(MODEL)


def noisy_readings(n: int, noise: float, seed: int = 3) -> list[tuple[float, float, float]]:
    """Readings from `n` random cell centres to MAILBOX, the range with Gaussian noise of `noise` metres."""
    rng = np.random.default_rng(seed)
    cells = rng.integers(0, 40, (n, 2)) + 0.5
    ranges = np.hypot(cells[:, 0] - MAILBOX[0], cells[:, 1] - MAILBOX[1]) + rng.normal(0, noise, n)
    return [(float(a), float(b), float(max(r, 0.0))) for (a, b), r in zip(cells, ranges)]


def spied_source(agent, calls: list) -> EstimateSource:
    """The shipped agent's estimate source, recording the world arguments and spread of every compute."""
    source = EstimateSource.for_model(agent.model, None, agent.obs_mode, WorldConfig(respawn=True), seed=2)
    real = source.compute

    def compute(*args, **kwargs):
        out = real(*args, **kwargs)
        calls.append((kwargs, out[0].rollout_spread))
        return out

    source.compute = compute  # type: ignore[method-assign]
    return source


def decision_state(agent):
    env = MailboxSearchEnv(GridWorld(WorldConfig()), "episodic", agent.obs_mode)
    obs, _ = env.reset(seed=5)
    return env, obs


def test_the_carried_estimate_uses_the_learned_noise_and_widens_by_its_uncertainty(agent):
    calls: list = []
    source = spied_source(agent, calls)
    env, obs = decision_state(agent)
    world = FlightWorld(WorldConfig())
    readings = noisy_readings(60, 1.0)
    for r in readings:
        world.reading(*r)
    for i in range(12):
        world.move(failed=i == 0, seconds=2.0 + 0.1 * i)
    drones = Drones.at(env.builder.discrete, readings[-1][2], env.builder.belief)
    est = world.estimates(source, drones, obs, readings, 60)
    noise = world.learner.noise().estimate
    kwargs, own_spread = calls[-1]
    # The sensor's 1 m, not the assumed 0.3 m: simulated as the posterior mean, the mailbox posterior weighed with
    # it too, the failure share the one flown (1 of 12).
    assert 0.75 < noise.value < 1.3 and noise.low < 1.0 < noise.high
    assert kwargs["range_noise"] == pytest.approx(noise.value)
    assert kwargs["range_sigma"] == pytest.approx(noise.value) and kwargs["range_sigma"] > RANGE_SIGMA_M
    assert kwargs["sigma"] == pytest.approx(1 / 12)
    # The carried spread is the estimate's own and the parameters' contribution together, and that contribution
    # is not nothing: the interval of 60 readings and of 12 moves moves the success estimate.
    assert world.extra is not None and world.extra.max() > 0
    assert est.rollout_spread == pytest.approx(tuple(combined_spread(np.array(own_spread), world.extra)))
    assert all(c >= o for c, o in zip(est.rollout_spread, own_spread))
    learned = world.as_dict()
    assert learned["range_sigma"][0] == pytest.approx(noise.value, abs=1e-4) and learned["range_readings"] == 60
    assert learned["move_failures"][0] == pytest.approx(1 / 12, abs=1e-4) and learned["moves"] == 12
    assert learned["seconds_per_move"][0] == pytest.approx(2.55) and learned["seconds_per_move"][1] < 2.55


def test_without_readings_of_noise_the_estimate_keeps_an_exact_sensor(agent):
    calls: list = []
    source = spied_source(agent, calls)
    env, obs = decision_state(agent)
    world = FlightWorld(WorldConfig())
    readings = noisy_readings(30, 0.0)
    for r in readings:
        world.reading(*r)
    drones = Drones.at(env.builder.discrete, readings[-1][2], env.builder.belief)
    world.estimates(source, drones, obs, readings, 60)
    kwargs, _ = calls[-1]
    assert kwargs["range_noise"] == 0.0 and kwargs["sigma"] == 0.0
    assert kwargs["range_sigma"] < RANGE_SIGMA_M  # consistent readings: the posterior narrows below the prior


def test_segments_follow_finds_and_episodes():
    world = FlightWorld(WorldConfig())
    world.reading(1.5, 1.5, 3.0)
    world.found(4.2, 1.9)
    world.new_episode()  # after a find the next segment is already open: no empty one
    world.reading(10.5, 10.5, 5.0)
    world.new_episode()  # an episode that ended without a find: its mailbox stays unknown
    world.reading(20.5, 20.5, 7.0)
    assert [len(s) for s in world.learner.segments] == [1, 1, 1]
    assert world.learner.mailboxes == [(4.5, 1.5), None, None]


def test_move_failures_say_which_moves_count_and_failed():
    config = WorldConfig()
    f = MoveFailures()
    assert f.record(config, (5, 5), 0, False, (5.5, 4.5)) is False  # left, arrived
    assert f.record(config, (5, 5), 0, False, (5.5, 5.5)) is True  # left, stayed: failed
    assert f.record(config, (0, 0), 0, True, (0.5, 0.5)) is None  # a refused move out of the square: not counted
    assert (f.moves, f.failed) == (2, 1)


def test_the_flight_log_carries_what_was_learned():
    log = FlightLog("episodic", "belief", learned={"range_sigma": [1.0, 0.9, 1.1]},
                    estimate_timing={"decisions": 3})
    doc = json.loads(json.dumps(log.as_dict()))
    assert doc["learned"]["range_sigma"] == [1.0, 0.9, 1.1] and doc["estimate_timing"]["decisions"] == 3


def fly_noisy(agent, range_noise: float, steps: int, calls: list) -> tuple[dict, list]:
    """Fly the shipped belief agent for `steps` decisions through a held vehicle with that range noise; `calls`
    receives the world arguments and spread of every estimate the pilot computed. Returns the flight log's dict and
    the decisions sent."""
    from lockstep_support import start_held_vehicle
    from learner.flight.backend import FlightSettings
    from learner.flight.pilot import FlightGoal, fly
    from xdrone.scenario.processes import end_process, free_udp_port

    port = free_udp_port()
    proc = start_held_vehicle(port, "--respawn", "--mailboxes", "31.5,27.5;8.5,33.5;20.5,5.5",
                              "--range-noise", str(range_noise), "--sensor-seed", "11")
    try:
        source = spied_source(agent, calls)
        log = fly(agent.model, f"udpout:127.0.0.1:{port}", "episodic", agent.obs_mode,
                  FlightGoal(episodes=10, steps=steps, land=False), FlightSettings(start_cell=(12, 8)),
                  seed=1, estimates=source)
    finally:
        end_process(proc, 10)
    return log.as_dict(), [rec.decision for rec in log.steps]


@pytest.mark.slow
def test_a_flight_with_a_noisy_range_sensor_learns_its_noise(agent):
    calls: list = []
    noisy, _ = fly_noisy(agent, 1.0, 40, calls)
    learned = noisy["learned"]
    value, low, high = learned["range_sigma"]
    assert learned["range_readings"] >= 35
    assert 0.75 < value < 1.3 and low < high
    # The pilot's last estimate was computed with it: simulated noise and the posterior's error the learned value
    # (the log's figures are rounded to 1e-4).
    assert len(calls) == len(noisy["steps"])
    kwargs, _ = calls[-1]
    assert kwargs["range_noise"] == pytest.approx(value, abs=1e-3) == learned["arguments"][1]
    assert kwargs["range_sigma"] == pytest.approx(value, abs=1e-3) and kwargs["range_sigma"] > RANGE_SIGMA_M
    assert learned["moves"] > 0 and learned["seconds_per_move"][0] > 0
    assert noisy["estimate_timing"]["decisions"] == len(noisy["steps"])
    # In lockstep each estimate was computed while the vehicle simulated its decision's move.
    assert noisy["lockstep"]["active"] and noisy["lockstep"]["estimates_in_moves_s"] > 0
    # The same vehicle with an exact sensor: what is learned is well under the assumed 0.3 m.
    calls.clear()
    exact, decisions = fly_noisy(agent, 0.0, 15, calls)
    assert exact["learned"]["range_sigma"][0] < RANGE_SIGMA_M and calls[-1][0]["range_sigma"] < RANGE_SIGMA_M
    # Seeded and in lockstep, the flight and every estimate it carried repeat exactly.
    again, repeated = fly_noisy(agent, 0.0, 15, [])
    assert len(decisions) == len(repeated) == 15 and again["learned"] == exact["learned"]
    np.testing.assert_array_equal([d.to_floats() for d in repeated], [d.to_floats() for d in decisions])  # NaN = NaN


def test_the_companion_carries_the_estimates_intervals_and_the_learned_noise(agent):
    from protocol.decision_extension import DecisionExtension

    source = spied_source(agent, [])
    env, obs = decision_state(agent)
    world = FlightWorld(WorldConfig())
    assert world.extension(3, 1, source).range_sigma == pytest.approx((np.nan,) * 3, nan_ok=True)
    readings = noisy_readings(40, 1.0)
    for r in readings:
        world.reading(*r)
    drones = Drones.at(env.builder.discrete, readings[-1][2], env.builder.belief)
    world.estimates(source, drones, obs, readings, 60)
    ext = world.extension(7, 2, source)
    noise = world.learner.noise().estimate
    assert (ext.step, ext.episode) == (7, 2)
    assert ext.range_sigma == pytest.approx((noise.value, noise.low, noise.high))
    low, high = source.intervals
    assert ext.steps_low == pytest.approx(tuple(low[0]), nan_ok=True)
    assert ext.steps_high == pytest.approx(tuple(high[0]), nan_ok=True)
    back = DecisionExtension.from_message(ext.encode())
    assert back.range_sigma == pytest.approx(ext.range_sigma, rel=1e-6)
