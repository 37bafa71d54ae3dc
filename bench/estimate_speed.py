"""Benchmark: the carried success estimate's cost per decision, as the pilot computes it, without a vehicle.

Run: .venv/bin/python bench/estimate_speed.py [--model mission_files/models/episodic-belief] [--noise 0,0.3,1]
                                              [--episodes 4] [--seed 1] [--repeat 3] [--digest]

The pilot computes, before every move, the range noise it learnt from the readings so far, the agent's belief
weighed with it, and the estimate the decision carries (`learner.flight.pilot.flight_estimates` with its
`FlightWorld`: the rollouts of the agent's policy, the parameters' spread every few decisions). Here the same
calls run on the grid world's episodes (the agent's own greedy moves, the readings from the cell centres with the
range noise given), so the estimate's cost can be measured on its own: milliseconds per decision, median, 90th
percentile and mean (CPU time of this process: a busy machine moves it far less than wall time), and the wall
time of each part (`FlightWorld.timing`). This machine's CPU time moves by a quarter between runs of the same work,
so `--repeat N` runs each level N times (the same decisions) and prints the median run and the range of the means.
`--digest` prints a hash of every
estimate and companion computed, so a change meant to leave the estimates alone can be checked number for number.
Prints figures; not a pass/fail test.
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import xdrone.cli  # noqa: E402,F401  (first: it sets the pilot's BLAS threads before numpy loads)

import numpy as np  # noqa: E402

from flightsim.grid import Noise  # noqa: E402
from learner.dqn.model_io import load_agent  # noqa: E402
from learner.estimates.decision_estimates import EstimateSource  # noqa: E402
from learner.flight.pilot import flight_estimates  # noqa: E402
from learner.flight.world import FlightWorld  # noqa: E402
from learner.policy import q_values  # noqa: E402
from learner.task.grid_env import make_grid_env  # noqa: E402
from learner.task.search_env import EPISODE_LIMIT  # noqa: E402

DEFAULT_MODEL = Path(__file__).resolve().parents[1] / "mission_files" / "models" / "episodic-belief"


def numbers(est, ext) -> list[float]:
    """Every number of an estimate and its companion, flat (NaN where none)."""
    out: list[float] = []
    for v in (*est.rollout_success, *est.rollout_steps, *est.rollout_spread, est.rollout_candidates,
              *ext.steps_low, *ext.steps_high, *ext.range_sigma, *ext.steps_order, ext.belief_noise):
        out.append(float(v))
    return out


@dataclass
class GridDecision:
    """One decision of a grid episode as the pilot meets it: the readings since the episode began or the last find,
    the steps left, the episode, and the observation the agent moves on (the caller may weigh it again)."""

    readings: list
    left: int
    episode: int
    obs: np.ndarray


def grid_decisions(agent, env, world: FlightWorld, episodes: int, seed: int, steps: int) -> Iterator[GridDecision]:
    """The decisions of the agent's greedy grid episodes, each reading told to the flight's `world` as the pilot tells
    it; after each is yielded the agent takes its greedy move on the decision's `obs`."""
    for episode in range(episodes):
        readings: list[tuple[float, float, float]] = []
        if agent.obs_mode == "belief":
            env.builder.range_sigma = world.weigh_noise()
        obs = env.reset(seed=seed * 1000 + episode)[0]
        episode_step = 0
        while True:
            north, east = env.backend.position
            readings.append((north, east, env.backend.range))
            world.reading(north, east, env.backend.range)
            del readings[:-EPISODE_LIMIT]
            left = EPISODE_LIMIT - episode_step if agent.task == "episodic" else EPISODE_LIMIT
            d = GridDecision(readings, left, episode, obs)
            yield d
            action = int(np.argmax(q_values(agent.model, d.obs[None])[0]))
            obs, _, terminated, truncated, info = env.step(action)
            world.move(bool(info.get("refused", False)), 2.0)
            episode_step += 1
            if info["found"]:
                readings.clear()
                world.found(*env.backend.position)
            if terminated or truncated or (agent.task != "episodic" and episode_step >= steps):
                world.new_episode()
                break


def grid_setup(model: Path, noise: float):
    """(agent, its grid env with the range noise, the flight's world) as the pilot starts them."""
    agent = load_agent(model)
    env = make_grid_env(agent.task, agent.obs_mode, noise=Noise(range_noise=(noise, noise)))
    env.known_noise = False  # as in flight: the belief weighs with the noise learnt from the readings
    return agent, env, FlightWorld(env.backend.config)


def run(model: Path, noise: float, episodes: int, seed: int, steps: int,
        record: list | None = None) -> tuple[list[float], dict, str]:
    """(ms per decision, the world's timing per part, a digest of every estimate) over the episodes; `record` gets
    every estimate's numbers."""
    agent, env, world = grid_setup(model, noise)
    source = EstimateSource.for_model(agent.model, Path(model) if Path(model).is_dir() else Path(model).parent,
                                      agent.obs_mode, env.backend.config, seed=seed)
    digest = hashlib.sha256()
    spent: list[float] = []
    decisions = 0
    for d in grid_decisions(agent, env, world, episodes, seed, steps):
        t0 = time.process_time()
        if agent.obs_mode == "belief":
            d.obs = env.builder.weigh_with(world.weigh_noise())
        est = flight_estimates(source, env, d.obs, d.readings, d.left, 0.0, world)
        ext = world.extension(decisions, d.episode, source)
        spent.append(1000.0 * (time.process_time() - t0))
        digest.update(repr((est, ext)).encode())
        if record is not None:
            record.append(numbers(est, ext))
        decisions += 1
    return spent, world.timing(source), digest.hexdigest()[:16]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", type=Path, default=DEFAULT_MODEL)
    p.add_argument("--noise", default="0,0.3,1", help="range noise levels, metres, comma-separated")
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--steps", type=int, default=100, help="non-episodic: decisions per episode")
    p.add_argument("--repeat", type=int, default=1, help="runs of each level (the same decisions): the median run")
    p.add_argument("--digest", action="store_true", help="print a hash of every estimate computed")
    p.add_argument("--save", type=Path, help="write every estimate's numbers (.npy, one row a decision) for --compare")
    p.add_argument("--compare", type=Path, help="the largest difference from the numbers --save wrote")
    args = p.parse_args(argv)
    print(f"model {args.model}, {args.episodes} episodes from seed {args.seed}")
    record: list = []
    for level in (float(v) for v in args.noise.split(",")):
        runs = [run(args.model, level, args.episodes, args.seed, args.steps, record if k == 0 else None)
                for k in range(max(1, args.repeat))]
        means = sorted(statistics.fmean(r[0]) for r in runs)
        spent, timing, digest = sorted(runs, key=lambda r: statistics.fmean(r[0]))[len(runs) // 2]
        s = sorted(spent)
        parts = ", ".join(f"{k} {1000 * v:.1f}" for k, v in timing["per_decision_s"].items())
        spread = f"; means of {len(runs)} runs {means[0]:.1f}-{means[-1]:.1f}" if len(runs) > 1 else ""
        print(f"range noise {level:g} m: {len(s)} decisions, CPU ms per decision median {statistics.median(s):.1f}, "
              f"p90 {s[int(0.9 * (len(s) - 1))]:.1f}, mean {statistics.fmean(s):.1f}  ({parts}; "
              f"{timing['spread_runs']} spread runs{spread})" + (f"  digest {digest}" if args.digest else ""))
    got = np.array(record)
    if args.save:
        np.save(args.save, got)
    if args.compare:
        want = np.load(args.compare)
        if want.shape != got.shape:
            print(f"compare: {len(want)} decisions there, {len(got)} here")
        else:
            same_nan = np.array_equal(np.isnan(want), np.isnan(got))
            diff = np.nanmax(np.abs(want - got)) if same_nan else np.inf
            print(f"compare: largest difference {diff:.3g} over {got.size} numbers (NaNs {'alike' if same_nan else 'differ'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
