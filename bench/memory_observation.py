"""Experiment: does more memory in the observation fix the typical seed?

Two measurements on the grid backend, greedy agents, SB3's DQN (the project's policy and settings):
- `--agents`: agents trained on the `history` observation stacked over the last K steps
  (Gymnasium's `FrameStackObservation`; K = 1 is the shipped observation), for training seeds
  0..N-1: non-episodic finds per 1000 steps over mailbox seeds 0-19 (`non-episodic-away`,
  200 000 steps, lr 3e-4: the shipped model's recipe), episodic success and steps / optimal
  over 1000 episodes (35 000 steps, the paper's settings).
- `--bound`: what the range sensor allows at all: a Bayes policy (the posterior over mailbox
  cells from every reading since the start, `learner.estimates.rollouts.mailbox_posterior`, one-step
  lookahead on the expected Manhattan distance) on exact ranges and on ranges rounded to 1 m.

It is an experiment, not a product path: the stacked observation is not an observation mode of
the project (the decision message, the station and the flight backend know `paper` and `history`).

    .venv/bin/python bench/memory_observation.py --bound
    .venv/bin/python bench/memory_observation.py --greedy-belief   # the belief mode's hand policy, ~10 s
    .venv/bin/python bench/memory_observation.py --agents --k 2 --seeds 4 --jobs 2   # ~15 min on 2 cores
    .venv/bin/python bench/memory_observation.py --noisy-bound 0,0.5,1   # the Bayes policy told the true noise

`--noisy-bound`: the same Bayes policy on what the agents read in a noisy grid world (`flightsim.grid.Noise`): the
range bin of a noisy reading, weighed by `learner.task.belief.GaussianFilter` with the true noise (the noise plus
the bin's rounding), episodic on learner.experiments.evaluate's episodes and 150-step limit, non-episodic finds in
1000 steps on mailbox seeds 0-19 (the posterior starts over after each find).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

EVAL_SEED = 10_000
"""First seed of the 1000 episodic evaluation episodes (the shipped figures use learner.experiments.evaluate's)."""
LIMIT = 100


def make(task: str, k: int, reward: str | None = None, limit: int | None = None):
    """The grid env with the `history` observation, stacked over the last k steps when k > 1."""
    from gymnasium.wrappers import FrameStackObservation

    from learner.task.grid_env import make_grid_env

    env = make_grid_env(task, "history", reward=reward, max_episode_steps=limit)
    return FrameStackObservation(env, k) if k > 1 else env


def finds(model, k: int, seeds=range(20), steps: int = 1000) -> list[int]:
    """Mailboxes found by the greedy agent in `steps` non-episodic steps, per mailbox seed."""
    out = []
    env = make("non-episodic", k)
    for s in seeds:
        obs, _ = env.reset(seed=s)
        for _ in range(steps):
            action, _ = model.predict(obs, deterministic=True)
            obs, *_ = env.step(int(action))
        out.append(int(env.unwrapped.finds))
    return out


def success_and_ratio(env, act, episodes: int, first_seed: int, limit: int) -> tuple[float, float]:
    """(success, mean steps / optimal over successes) of `act(env, obs, t)` (t: step in the episode) on the
    episodic `env`, over the episodes seeded first_seed + i, each at most `limit` steps."""
    from learner.experiments.evaluate import optimal_steps

    ok, ratios = 0, []
    for i in range(episodes):
        obs, _ = env.reset(seed=first_seed + i)  # a seeded reset re-seeds the whole env (and clears the frames)
        opt = optimal_steps(env.unwrapped)
        for t in range(1, limit + 1):
            obs, _, term, trunc, _ = env.step(act(env, obs, t))
            if term:
                ok += 1
                ratios.append(t / max(opt, 1))
                break
            if trunc:
                break
    return ok / episodes, float(np.mean(ratios)) if ratios else float("nan")


def episodic(act, k: int, episodes: int = 1000) -> tuple[float, float]:
    """`success_and_ratio` of `act` on this bench's episodic task with `k` steps of history."""
    return success_and_ratio(make("episodic", k, limit=LIMIT), act, episodes, EVAL_SEED, LIMIT)


def train_one(task: str, k: int, seed: int) -> dict:
    """Train one stacked-observation agent with the shipped recipe of its task and evaluate it."""
    import torch
    from stable_baselines3 import DQN

    from learner.dqn.config import PAPER, learning_starts_for
    from learner.policy import DQNMlpPolicy

    torch.set_num_threads(1)
    steps, lr, reward = (200_000, 3e-4, "non-episodic-away") if task == "non-episodic" else (35_000, None, None)
    env = make(task, k, reward=reward)
    env.reset(seed=seed)
    kw = PAPER.dqn_kwargs() | {"learning_starts": learning_starts_for(PAPER, steps)}
    if lr is not None:
        kw["learning_rate"] = lr
    model = DQN(DQNMlpPolicy, env, seed=seed, verbose=0, device="cpu", **kw)
    model.learn(total_timesteps=steps)
    res = {"task": task, "k": k, "seed": seed, "steps": steps}
    if task == "non-episodic":
        f = finds(model, k)
        return res | {"finds": f, "mean": float(np.mean(f)), "min": int(min(f))}
    success, ratio = episodic(lambda env, obs, t: int(model.predict(obs, deterministic=True)[0]), k)
    return res | {"success": success, "ratio": ratio}


def bayes_action(env, rounded: bool, history: list) -> int:
    """One-step lookahead on the expected Manhattan distance under the posterior of the readings so far."""
    from learner.estimates.rollouts import cell_centres, mailbox_posterior
    from protocol.actions import N_ACTIONS

    b = env.unwrapped.backend
    cfg = b.config
    reading = round(b.range) if rounded else b.range
    if not history or history[-1][:2] != tuple(b.position):
        history.append((*b.position, reading))
    w = mailbox_posterior(np.array(history), cfg, 0.29 if rounded else 1e-3)  # 0.29 m: a 1 m rounding's sd
    cand = cell_centres(cfg)
    pos = np.array(b.position)
    best, best_cost = 0, np.inf
    for a in range(N_ACTIONS):
        trial = copy.deepcopy(b)  # where `a` leads: a dry run on a copy of the grid world
        trial.move(a)
        nxt = np.array(trial.position)
        if np.allclose(nxt, pos):
            continue  # into the border
        cost = float((w * (np.abs(cand[:, 0] - nxt[0]) + np.abs(cand[:, 1] - nxt[1]))).sum())
        if cost < best_cost:
            best, best_cost = a, cost
    return best


def bound(episodes: int) -> None:
    """Print the Bayes policy's success and path ratio on exact and on rounded ranges."""
    for rounded in (False, True):
        history: list = []

        def act(env, obs, t, rounded=rounded, history=history):
            if t == 1:  # a new episode: no readings yet
                history.clear()
            return bayes_action(env, rounded, history)

        success, ratio = episodic(act, 1, episodes)
        kind = "ranges rounded to 1 m" if rounded else "exact ranges"
        print(f"Bayes one-step policy, every reading since the start, {kind}: success {success:.3f}, "
              f"steps / optimal {ratio:.3f} over {episodes} episodes", flush=True)


def greedy_belief(episodes: int) -> None:
    """Print success and path ratio of the hand policy "move towards the largest share" over the `belief`
    observation's filter, on the shipped figures' episodes (learner.experiments.evaluate's seeds and 150-step limit)."""
    from learner.experiments.evaluate import EVAL_SEED as SHIPPED_EVAL_SEED
    from learner.task.grid_env import make_grid_env
    from learner.task.search_env import EPISODE_LIMIT

    shares = slice(8, 12)  # x, y, d, the change, the one-hot of the previous action, then the four shares
    def towards_largest_share(env, obs, t: int) -> int:
        return int(np.argmax(obs[shares]))

    success, ratio = success_and_ratio(make_grid_env("episodic", "belief"), towards_largest_share, episodes,
                                       SHIPPED_EVAL_SEED, EPISODE_LIMIT)
    print(f"towards the largest share of the belief's cells: success {success:.3f}, steps / optimal "
          f"{ratio:.3f} over {episodes} episodes", flush=True)


def bayes_step(filt, cell: tuple[int, int], cfg) -> int:
    """The Bayes one-step policy over a `GaussianFilter`: the move (inside the square) that minimises the expected
    Manhattan distance to the mailbox under the posterior of the readings so far."""
    from flightsim.grid import MOVES, inside
    from learner.task.belief import reading_sigma
    from protocol.mailbox_posterior import cell_centres

    # the filter keeps sums of squared residuals: the Gaussian log-likelihood is -squares / (2 s^2)
    log_lik = -filt.squares[0] / (2.0 * max(reading_sigma(filt.range_noise, filt.distance_bin) ** 2, 1e-6))
    w = np.exp(log_lik - log_lik.max())
    w /= w.sum()
    cand = cell_centres(cfg.size, cfg.cell)
    best, best_cost = 0, np.inf
    for a, (dn, de) in enumerate(MOVES):
        n, e = cell[0] + dn, cell[1] + de
        if not inside(n, e, cfg.cells):
            continue
        cost = float((w * (np.abs(cand[:, 0] - (n + 0.5) * cfg.cell) + np.abs(cand[:, 1] - (e + 0.5) * cfg.cell))).sum())
        if cost < best_cost:
            best, best_cost = a, cost
    return best


def _bayes_run(env, noise_m: float, steps: int, episodic: bool) -> tuple[int, int]:
    """(steps flown, finds) of the Bayes policy told the true noise on a reset env (episodic: to the first find)."""
    from learner.task.belief import GaussianFilter

    b, cfg = env.backend, env.backend.config
    d = env.builder.discrete
    filt = GaussianFilter(cfg, noise_m)
    filt.add(d.x, d.y, d.d)
    finds = 0
    for t in range(1, steps + 1):
        _, _, term, trunc, info = env.step(bayes_step(filt, b.cell, cfg))
        d = env.builder.discrete
        if info["found"]:
            finds += 1
            if episodic:
                return t, finds
            filt = GaussianFilter(cfg, noise_m)  # the readings now are to the next mailbox
        filt.add(d.x, d.y, d.d)
        if trunc:
            break
    return steps, finds


def noisy_bound(levels: list[float], episodes: int, seeds: int = 20) -> list[dict]:
    """The Bayes policy told the true noise at each level: episodic success and steps / optimal, finds per 1000."""
    from flightsim.grid import EPISODE_LIMIT, Noise
    from learner.experiments.evaluate import EVAL_SEED as SHIPPED_EVAL_SEED, optimal_steps
    from learner.task.grid_env import make_grid_env

    out = []
    for level in levels:
        noise = Noise((level, level))
        env = make_grid_env("episodic", "paper", noise=noise)
        ok, ratios = 0, []
        for i in range(episodes):
            env.reset(seed=SHIPPED_EVAL_SEED + i)
            opt = optimal_steps(env)
            t, found = _bayes_run(env, level, EPISODE_LIMIT, True)
            if found:
                ok += 1
                ratios.append(t / max(opt, 1))
        finds = []
        env = make_grid_env("non-episodic", "paper", noise=noise)
        for s in range(seeds):
            env.reset(seed=s)
            finds.append(_bayes_run(env, level, 1000, False)[1])
        res = {"policy": "bayes", "range_noise": level, "success": ok / episodes, "ratio": float(np.mean(ratios)),
               "episodes": episodes, "finds_mean": float(np.mean(finds)), "finds_min": int(min(finds))}
        print(json.dumps(res), flush=True)
        out.append(res)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the chosen measurements and print one JSON line per agent."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bound", action="store_true", help="the Bayes policy's figures")
    ap.add_argument("--agents", action="store_true", help="train and evaluate stacked-observation agents")
    ap.add_argument("--greedy-belief", action="store_true",
                    help="the hand policy towards the largest share over the belief observation's filter")
    ap.add_argument("--noisy-bound", default=None, metavar="LEVELS",
                    help="the Bayes policy told the true noise at these range-noise levels (metres), e.g. 0,0.5,1")
    ap.add_argument("--k", type=int, default=2, help="steps of history stacked (1 = the shipped observation)")
    ap.add_argument("--seeds", type=int, default=4, help="training seeds 0..N-1 per task")
    ap.add_argument("--tasks", default="episodic,non-episodic")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    if args.bound:
        bound(args.episodes)
    if args.noisy_bound:
        noisy_bound([float(v) for v in args.noisy_bound.split(",")], args.episodes)
    if args.greedy_belief:
        greedy_belief(args.episodes)
    if args.agents:
        jobs = [(t, args.k, s) for t in args.tasks.split(",") for s in range(args.seeds)]
        with ProcessPoolExecutor(args.jobs) as pool:
            for res in pool.map(train_one, *zip(*jobs)):
                print(json.dumps(res), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
