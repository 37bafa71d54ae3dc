"""Benchmark: the rollout estimate's cost and its Monte-Carlo error at other sampling budgets.

Run: .venv/bin/python bench/estimate_budget.py [--model mission_files/models/episodic-belief] [--noise 0.3]
                                              [--episodes 3] [--seed 1] [--steps 100]
                                              [--budgets 32x4,32x2,16x4,16x2]
                                              [--reference 128x16]

The estimate draws up to C candidate mailboxes from the readings' posterior and runs R rollouts per candidate and
action (`RolloutSettings`: `max_candidates` C, `random_repeats` R; the shipped budget is 32x4). Its Monte-Carlo
error shrinks with C x R and its cost grows with it. On the grid episodes of bench/estimate_speed.py (the agent's
own greedy moves, readings with the range noise given, the world learnt from them as the pilot learns it), every
decision is estimated at each budget and at a reference budget far above them, each with its own random numbers.
Per budget it prints:

- CPU ms per decision (median and mean; the rollout estimate alone, without the learnt world or the spread);
- the RMS difference from the reference: success in percentage points, expected steps in steps;
- how often the move it ranks best (most likely to find, then quickest) is not the reference's, counted where the
  reference's best two moves differ by at least one step or 5 points;
- the mean spread the decision carries (its own standard error of the success), beside the RMS difference: whether
  the spread still says how far off the success may be.

The reference has an error of its own (its spread is printed too). Prints figures; not a pass/fail test.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import xdrone.cli  # noqa: E402,F401  (first: it sets the pilot's BLAS threads before numpy loads)

import numpy as np  # noqa: E402

from bench.estimate_speed import grid_decisions, grid_setup  # noqa: E402
from learner.estimates.rollout_estimate import RolloutSettings, estimate  # noqa: E402
from learner.estimates.rollouts import Drones, greedy_layers, warm_up  # noqa: E402

DEFAULT_MODEL = Path(__file__).resolve().parents[1] / "mission_files" / "models" / "episodic-belief"


def budget(text: str) -> RolloutSettings:
    """'CxR' as the estimate's settings: C candidates, R rollouts per candidate and action."""
    c, _, r = text.partition("x")
    try:
        settings = RolloutSettings(max_candidates=int(c), random_repeats=int(r))
    except ValueError:
        raise SystemExit(f"estimate_budget: a budget is CxR (two whole numbers), got {text!r}")
    if settings.max_candidates < 1 or settings.random_repeats < 1:
        raise SystemExit(f"estimate_budget: a budget's numbers must be at least 1, got {text!r}")
    return settings


def best(success: np.ndarray, steps: np.ndarray) -> tuple[int, float]:
    """(the move ranked best: most likely to find, then quickest; how clearly: the margin to the second, in steps,
    a 5-point success difference counting as one step)."""
    key = success * 20.0 - np.where(np.isfinite(steps), steps, 1e6)  # 5 points weigh as much as a step
    order = np.argsort(-key)
    return int(order[0]), float(key[order[0]] - key[order[1]])


def decisions(model: Path, noise: float, episodes: int, seed: int, steps: int):
    """Each decision state of the agent's grid episodes (`estimate_speed.grid_decisions`): (drones, readings, steps
    left, world arguments, agent, config)."""
    agent, env, world = grid_setup(model, noise)
    for d in grid_decisions(agent, env, world, episodes, seed, steps):
        if agent.obs_mode == "belief":
            d.obs = env.builder.weigh_with(world.weigh_noise())
        noise_post = world.noise_posterior()
        args = world.arguments(noise_post.estimate if noise_post else None, world.learner.failures().estimate)
        drones = Drones.at(env.builder.discrete, d.readings[-1][2], *env.builder.belief_filter())
        yield drones, np.array(d.readings), d.left, args, agent, env.backend.config


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", type=Path, default=DEFAULT_MODEL)
    p.add_argument("--noise", type=float, default=0.3, help="range noise, metres")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--steps", type=int, default=100, help="non-episodic: decisions per episode")
    p.add_argument("--budgets", default="32x4,32x2,16x4,16x2", help="CxR budgets, comma-separated")
    p.add_argument("--reference", default="128x16", help="the reference budget, CxR")
    args = p.parse_args(argv)
    budgets = {text: budget(text) for text in args.budgets.split(",")}
    reference = budget(args.reference)
    print(f"model {args.model}, {args.episodes} episodes from seed {args.seed}, range noise {args.noise:g} m, "
          f"reference {args.reference}")
    cpu: dict[str, list[float]] = {k: [] for k in budgets}
    diff_p: dict[str, list[float]] = {k: [] for k in budgets}
    diff_s: dict[str, list[float]] = {k: [] for k in budgets}
    spread: dict[str, list[float]] = {k: [] for k in [*budgets, "reference"]}
    other_best = {k: 0 for k in budgets}
    clear = 0
    warmed = False
    for n, (drones, history, left, world_args, agent, config) in enumerate(decisions(args.model, args.noise,
                                                                                     args.episodes, args.seed,
                                                                                     args.steps)):
        layers = greedy_layers(agent.model)
        if not warmed:
            if agent.obs_mode == "belief":
                warm_up(layers, config)
            warmed = True
        run = (agent.obs_mode, config, drones, [history], np.array([left]))
        ref = estimate(layers, *run, np.random.default_rng([args.seed, n, 0xBEEF]), *world_args, settings=reference)
        spread["reference"].extend(ref.spread[0])
        ref_best, margin = best(ref.success[0], ref.steps[0])
        clear += margin >= 1.0
        for k, (text, settings) in enumerate(budgets.items()):
            t0 = time.process_time()
            est = estimate(layers, *run, np.random.default_rng([args.seed, n, k]), *world_args, settings=settings)
            cpu[text].append(1000.0 * (time.process_time() - t0))
            diff_p[text].extend(100.0 * (est.success[0] - ref.success[0]))
            both = np.isfinite(est.steps[0]) & np.isfinite(ref.steps[0])
            diff_s[text].extend(est.steps[0][both] - ref.steps[0][both])
            spread[text].extend(est.spread[0])
            other_best[text] += margin >= 1.0 and best(est.success[0], est.steps[0])[0] != ref_best
    rms = lambda v: math.sqrt(statistics.fmean(np.square(v))) if len(v) else math.nan  # noqa: E731
    print(f"{n + 1} decisions; {clear} where the reference's best move is clear (>= 1 step or 5 points ahead); "
          f"the reference's own spread {100 * statistics.fmean(spread['reference']):.2f} points on average")
    print("| budget | CPU ms median / mean | success RMS diff (points) | its mean spread (points) | "
          "steps RMS diff | another best move |")
    print("|---|---|---|---|---|---|")
    for text in budgets:
        c = sorted(cpu[text])
        print(f"| {text} | {statistics.median(c):.1f} / {statistics.fmean(c):.1f} | {rms(diff_p[text]):.2f} | "
              f"{100 * statistics.fmean(spread[text]):.2f} | {rms(diff_s[text]):.2f} | "
              f"{other_best[text]} of {clear} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
