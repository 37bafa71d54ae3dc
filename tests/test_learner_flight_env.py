"""The flight-backend environment: the grid task flown by the JSBSim vehicle over MAVLink."""

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import learner  # noqa: F401  (registers xdrone/MailboxFlight-v0)
from lockstep_support import start_held_vehicle
from xdrone.scenario.processes import end_process, free_udp_ports

pytestmark = pytest.mark.slow


@pytest.fixture
def vehicle():
    (port,) = free_udp_ports(1)
    # held from boot for the pilot's lockstep (the environment's default), so the whole flight repeats exactly
    proc = start_held_vehicle(port, "--respawn", "--mailboxes", "20.5,23.5;5.5,5.5", "--range-noise", "0",
                              "--gps-noise", "0")
    try:
        yield port
    finally:
        end_process(proc, 10)


def test_flight_env_passes_check_env_and_matches_the_grid_rewards(vehicle):
    env = gym.make("xdrone/MailboxFlight-v0", connect=f"udpout:127.0.0.1:{vehicle}", task="episodic",
                   obs_mode="history").unwrapped
    from learner.flight.backend import FlightSettings

    env.backend.settings = FlightSettings(start_cell=(20, 20))
    obs, _ = env.reset(seed=0)
    assert env.backend.cell == (20, 20)
    assert obs.shape == (8,) and env.observation_space.contains(obs)
    # mailbox 3 m east: three moves right, each closer (-0.1 + 1), the last a find (+100)
    rewards = []
    for _ in range(3):
        obs, r, term, trunc, info = env.step(1)
        rewards.append(r)
    assert rewards[:2] == pytest.approx([0.9, 0.9])
    assert rewards[2] == pytest.approx(100.9) and term and info["found"]
    assert abs(env.backend.position[1] - 23.5) < 0.15
    # the observation after a move carries the size of the range change, as in the grid world
    assert env.builder.discrete.delta == -10
    # Gymnasium's own checker, with every step it takes flown by the vehicle. The pilot holds the
    # vehicle's clock (lockstep) and the vehicle was held from boot, so this whole test repeats
    # exactly, run after run: where each move settles no longer depends on wall-clock timing.
    # Within one run, though, the checker's two resets to seed 123 start from different flown
    # states, so their moves settle at different points within the arrival tolerance; its step
    # check compares observations with 0.1 m steps of range change. Settling to 2 cm keeps those
    # points within one step of each other (with the default 0.1 m this seed's change rounds apart).
    from mavclient.vehicle_link import ArrivalSettings

    env.backend.settings = FlightSettings(arrival=ArrivalSettings(tolerance_m=0.02, max_speed_ms=0.05, settle_s=0.5))
    check_env(env, skip_render_check=True)
    assert env.backend.link.lockstep.repeatable
    env.backend.link.close()
