"""The batched grid rollouts are the Gymnasium task, step for step, and the posterior is right."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import DQN

from flightsim.world import WorldConfig
from learner.experiments.evaluate import evaluate
from learner.task.grid_env import make_grid_env
from learner.estimates.rollouts import (Drones, action_outcome_stats, action_outcomes, greedy_layers, mailbox_posterior, move, observe,
                              posterior_sample, rollout)

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def _drones_of(envs) -> Drones:
    cells = np.array([e.backend.cell for e in envs])
    boxes = np.array([e.backend.world.mailbox for e in envs])
    return Drones.start(cells, boxes, envs[0].backend.config)


@pytest.mark.parametrize("mode", ["paper", "history", "history2", "belief"])
@pytest.mark.parametrize("task", ["episodic", "non-episodic"])
def test_batched_moves_equal_the_environment(task: str, mode: str) -> None:
    """Random moves (border refusals included) give exactly the env's observations and finds."""
    rng = np.random.default_rng(5)
    envs = [make_grid_env(task, mode) for _ in range(40)]
    obs = np.stack([e.reset(seed=100 + i)[0] for i, e in enumerate(envs)])
    d = _drones_of(envs)
    cfg = envs[0].backend.config
    assert np.array_equal(observe(d, mode, cfg), obs)
    alive = np.ones(len(envs), dtype=bool)
    finds = 0
    for _ in range(300):
        acts = rng.integers(0, 4, size=len(envs))
        found = move(d, acts, cfg, mode)
        for i, e in enumerate(envs):
            if not alive[i]:
                continue
            o, _, term, trunc, info = e.step(int(acts[i]))
            assert bool(info["found"]) == bool(found[i])
            if info["found"]:
                finds += 1
                alive[i] = False  # after a find the env respawns / ends; rollouts stop there
                continue
            assert np.array_equal(o, observe(d.take(np.array([i])), mode, cfg)[0]), f"row {i} differs"
            if trunc:
                alive[i] = False
    assert finds > 0 or mode == "paper"


@pytest.mark.parametrize("noise", [0.0, 0.7])
def test_the_likelihood_belief_of_the_rollouts_is_the_agents(noise: float) -> None:
    """With the belief weighing readings by their likelihood (the agent's `GaussianFilter`, as flown on a noisy
    sensor), the batched rollouts see exactly the env's observations, step for step, across a find."""
    rng = np.random.default_rng(6)
    envs = [make_grid_env("non-episodic", "belief") for _ in range(30)]
    for e in envs:
        e.builder.range_sigma = noise
    obs = np.stack([e.reset(seed=200 + i)[0] for i, e in enumerate(envs)])
    d = _drones_of(envs)
    d.belief_noise = np.full(len(envs), noise)
    cfg = envs[0].backend.config
    assert np.array_equal(observe(d, "belief", cfg), obs)
    assert np.array_equal(d.belief[0], envs[0].builder.belief_filter()[0][0])
    finds = 0
    for _ in range(120):
        acts = rng.integers(0, 4, size=len(envs))
        found = move(d, acts, cfg, "belief")
        seen = [e.step(int(a)) for e, a in zip(envs, acts)]
        assert [bool(info["found"]) for *_, info in seen] == found.tolist()
        for i in np.flatnonzero(found):  # the env respawns its mailbox and reads the range to the new one
            d.mailbox[i] = envs[i].backend.world.mailbox
            d.seen_range[i] = envs[i].backend.range
        d.restart_belief(np.flatnonzero(found), cfg)
        finds += int(found.sum())
        assert np.array_equal(np.stack([o for o, *_ in seen]), observe(d, "belief", cfg))
    assert finds > 0


def test_greedy_rollouts_equal_the_evaluation() -> None:
    """From the evaluation's starts, greedy rollouts succeed exactly where `evaluate` says."""
    model = DQN.load(MODELS / "episodic-history" / "model.zip", device="cpu")
    envs = [make_grid_env("episodic", "history") for _ in range(100)]
    for i, e in enumerate(envs):
        e.reset(seed=7_000 + i)
    d = _drones_of(envs)
    out = rollout(greedy_layers(model), "history", envs[0].backend.config, d, None, 150)
    ev = evaluate(model, "episodic", "history", episodes=100, seed=7_000)
    assert out.success.mean() == pytest.approx(ev.success_rate)
    assert out.steps[out.success].mean() == pytest.approx(ev.mean_steps)


def test_action_outcomes_follow_the_first_action() -> None:
    """Next to the mailbox, the move onto it succeeds in one step; with no steps left nothing does."""
    model = DQN.load(MODELS / "episodic-history" / "model.zip", device="cpu")
    cfg = WorldConfig()
    d = Drones.start(np.array([[10, 10]]), np.array([[10.5, 11.5]]), cfg)  # mailbox one cell east
    p, steps = action_outcomes(greedy_layers(model), "history", cfg, d, 150)
    assert p[0, 1] == 1.0 and steps[0, 1] == 1.0
    d = Drones.start(np.array([[10, 10]]), np.array([[10.5, 11.5]]), cfg)
    p0, _ = action_outcomes(greedy_layers(model), "history", cfg, d, 0)
    assert p0.sum() == 0.0
    d = Drones.start(np.array([[10, 10]]), np.array([[10.5, 11.5]]), cfg)
    p1, _ = action_outcomes(greedy_layers(model), "history", cfg, d, 1)
    assert p1[0].tolist() == [0.0, 1.0, 0.0, 0.0]


def test_posterior_keeps_the_true_cell_and_only_consistent_ones() -> None:
    """Exact readings from three places leave the true cell (and nothing inconsistent with them)."""
    cfg = WorldConfig()
    box = np.array([23.5, 7.5])
    spots = np.array([[2.5, 2.5], [2.5, 3.5], [3.5, 3.5]])
    hist = np.column_stack([spots, np.hypot(*(spots - box).T)])
    w = mailbox_posterior(hist, cfg, 1e-3)
    cells = (np.arange(cfg.cells) + 0.5)
    true_idx = int(np.floor(box[0]) * cfg.cells + np.floor(box[1]))
    assert w[true_idx] == pytest.approx(1.0)
    one = mailbox_posterior(hist[:1], cfg, 1e-3)
    # one reading: every cell at the same distance is equally likely, the rest are not
    ring = np.isclose(np.hypot(*(np.stack(np.meshgrid(cells, cells, indexing="ij")).reshape(2, -1).T - spots[0]).T),
                      hist[0, 2])
    assert one[ring].sum() == pytest.approx(1.0) and np.allclose(one[ring], one[ring][0])
    idx, wts = posterior_sample(one, 64, np.random.default_rng(0))
    assert set(idx) == set(np.flatnonzero(ring)) and wts.sum() == pytest.approx(1.0)


def test_action_outcome_stats_give_the_error_of_the_mean_steps() -> None:
    """The truth's standard error: 0 for one exact outcome per move, and sd / sqrt(successes) over random outcomes,
    with the same means as action_outcomes from the same draws."""
    model = DQN.load(MODELS / "episodic-history" / "model.zip", device="cpu")
    cfg = WorldConfig()
    layers = greedy_layers(model)
    start = (np.array([[10, 10]]), np.array([[30.5, 25.5]]))
    p, steps, se = action_outcome_stats(layers, "history", cfg, Drones.start(*start, cfg), 150)
    assert (se[p > 0] == 0.0).all()
    p, steps, se = action_outcome_stats(layers, "history", cfg, Drones.start(*start, cfg), 150, repeats=32,
                                        range_noise=1.0, rng=np.random.default_rng(3))
    p2, steps2 = action_outcomes(layers, "history", cfg, Drones.start(*start, cfg), 150, repeats=32, range_noise=1.0,
                                 rng=np.random.default_rng(3))
    assert np.array_equal(p, p2) and np.allclose(steps, steps2, equal_nan=True)
    # the same draws again, every outcome kept: the error is the sample sd over sqrt(successes)
    idx = np.repeat(np.arange(1), 4 * 32)
    first = np.tile(np.repeat(np.arange(4), 32), 1)
    out = rollout(layers, "history", cfg, Drones.start(*start, cfg).take(idx), first, 150, 0.0, 1.0,
                  np.random.default_rng(3))
    for a in range(4):
        ok = out.success[a * 32:(a + 1) * 32]
        s = out.steps[a * 32:(a + 1) * 32][ok].astype(float)
        assert se[0, a] == pytest.approx(s.std(ddof=1) / np.sqrt(len(s)))
        assert se[0, a] > 0
