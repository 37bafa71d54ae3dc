"""The flight-backend environment: the grid task flown by the JSBSim vehicle over MAVLink."""

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import learner  # noqa: F401  (registers xdrone/MailboxFlight-v0)
from xdrone.scenario.processes import Child, free_udp_ports

pytestmark = pytest.mark.slow


@pytest.fixture
def vehicle(tmp_path):
    (port,) = free_udp_ports(1)
    child = Child("vehicle", ["vehicle", "--link", f"udpin:127.0.0.1:{port}", "--speedup", "max", "--respawn",
                              "--mailboxes", "20.5,23.5;5.5,5.5", "--range-noise", "0", "--gps-noise", "0"], tmp_path / "vehicle.log",
                  ready_marker="ready")
    try:
        child.wait_ready(60)
        yield port
    finally:
        child.stop()


def test_flight_env_passes_check_env_and_matches_the_grid_rewards(vehicle):
    env = gym.make("xdrone/MailboxFlight-v0", connect=f"udpout:127.0.0.1:{vehicle}", task="episodic",
                   obs_mode="history").unwrapped
    from learner.flight_backend import FlightSettings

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
    # Gymnasium's own checker, with every step it takes flown by the vehicle. Its determinism check
    # compares observations whose range change has 0.1 m steps, while the pilot's timing (wall
    # clock at --speedup max) moves the point where a move counts as settled: with the default
    # 0.1 m tolerance a change near a rounding edge can round either way. Settling to 2 cm keeps
    # the flown positions well inside one step of the observation.
    from learner.vehicle_link import ArrivalSettings

    env.backend.settings = FlightSettings(arrival=ArrivalSettings(tolerance_m=0.02, max_speed_ms=0.05, settle_s=0.5))
    check_env(env, skip_render_check=True)
    env.backend.link.close()
