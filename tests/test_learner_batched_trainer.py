"""The batched trainer (learner/batched/dqn.py): SB3's DQN step for step, reproducible per seed.

Real SB3 on both sides, short runs (learning starts and the step/episode counts scale as
`train_agent` scales them).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import DQN

from learner.batched.dqn import AgentJob, BatchedDQN, group_jobs, learning_starts_for, train_agents_batched
from learner.batched.replay import StackedReplay
from learner.dqn.config import PAPER, DQNSettings
from learner.task.grid_env import make_grid_env
from learner.policy import DQNMlpPolicy
from learner.dqn.train import train_agent

STEPS = 1200  # learning starts at 334: ~216 gradient steps per agent


def _rows(path: Path) -> list[list[str]]:
    with path.open() as f:
        return list(csv.reader(f))


def _params(model) -> list[torch.Tensor]:
    return [t.detach().clone() for t in model.policy.state_dict().values()]


def _adam(model) -> dict:
    return model.policy.optimizer.state_dict()["state"]


def _same_model(a: Path, b: Path) -> bool:
    ma, mb = DQN.load(a, device="cpu"), DQN.load(b, device="cpu")
    sa, sb = _adam(ma), _adam(mb)
    return (all(torch.equal(x, y) for x, y in zip(_params(ma), _params(mb)))
            and sa.keys() == sb.keys()
            and all(torch.equal(sa[i][k], sb[i][k]) for i in sa for k in sa[i]))


@pytest.mark.parametrize("settings, reward", [
    (DQNSettings(), None),  # the paper's settings, shortened
    # clipping active on every step, target copies within the run, other SB3 knobs read from the DQN;
    # the options `xdrone train --lr/--dqn/--reward` set (another net, absolute learning start)
    # (the learning rate is left at 1e-3 here: the success network's target takes an argmax over Q, and
    # near-ties there turn float noise into different targets; --lr itself is tested in test_learner_cli)
    (DQNSettings(extra={
        "max_grad_norm": 0.05, "target_update_interval": 300, "train_freq": 2, "batch_size": 16,
        "gamma": 0.9, "exploration_fraction": 0.3, "net_arch": [32, 16], "learning_starts": 250}),
     "non-episodic-away"),
], ids=["paper", "clipped-target-knobs"])
def test_matches_sb3_dqn_step_for_step(tmp_path, settings, reward):
    """Same seed: the same episodes and probe steps as SB3's own DQN, Q-values and weights equal to float noise."""
    jobs = [AgentJob("episodic", "paper", 4, tmp_path / "b-ep", STEPS, settings),
            AgentJob("non-episodic", "history", 2, tmp_path / "b-ne", STEPS, settings,
                     reward)]
    # Two observation modes: two batches of one, so also the grouping is exercised.
    ours = train_agents_batched(jobs)
    for job, res in zip(jobs, ours):
        ref = train_agent(job.task, job.obs_mode, job.seed, tmp_path / f"sb3-{job.task}", settings, STEPS,
                          reward=job.reward)
        meta = json.loads((res.model_path.parent / "train.json").read_text())
        assert meta["reward"] == json.loads((ref.model_path.parent / "train.json").read_text())["reward"]
        assert meta["learning_starts"] == (250 if reward else learning_starts_for(PAPER, STEPS))
        a, b = _rows(res.qlog_path), _rows(ref.qlog_path)
        assert len(a) == len(b) > 3
        assert [r[:3] for r in a] == [r[:3] for r in b]  # step, episode, probe: the same trajectory
        qa, qb = np.array([r[3:] for r in a[1:]], float), np.array([r[3:] for r in b[1:]], float)
        assert np.abs(qa - qb).max() < 1e-4
        assert np.abs(qa[-1] - qa[0]).max() > 1e-3  # it did learn over the run
        ma, mb = DQN.load(res.model_path, device="cpu"), DQN.load(ref.model_path, device="cpu")
        for x, y in zip(_params(ma), _params(mb)):
            assert torch.allclose(x, y, atol=1e-5, rtol=1e-4)
        sa, sb = _adam(ma), _adam(mb)
        assert sa[0]["step"] == sb[0]["step"] > 100
        for i in sb:
            assert torch.allclose(sa[i]["exp_avg"], sb[i]["exp_avg"], atol=1e-6, rtol=1e-3)
            assert torch.allclose(sa[i]["exp_avg_sq"], sb[i]["exp_avg_sq"], atol=1e-8, rtol=1e-3)
        assert ma.num_timesteps == mb.num_timesteps and ma._episode_num == mb._episode_num
        assert ma._n_updates == mb._n_updates and ma.exploration_rate == mb.exploration_rate
        _same_estimates(res.model_path.parent, ref.model_path.parent)


def _same_estimates(ours: Path, ref: Path) -> None:
    """estimators.npz of the two trainers: the same tables, the same success network to float noise."""
    a, b = np.load(ours / "estimators.npz"), np.load(ref / "estimators.npz")
    assert sorted(a.files) == sorted(b.files)
    for name in ("keys", "visits", "successes", "base_rate", "task", "obs_mode"):
        assert np.array_equal(a[name], b[name]), name
    assert np.allclose(a["q_extremes"], b["q_extremes"], atol=1e-4, equal_nan=True)
    assert np.allclose(a["global_q"], b["global_q"], atol=1e-4)
    learned = [f for f in a.files if f.startswith("learned_")]
    assert learned
    for name in learned:
        assert np.allclose(a[name], b[name], atol=1e-4), name
    assert b["visits"].sum() > 0 and np.isfinite(b["q_extremes"]).any()


def test_replay_buffer_is_sb3s_bit_for_bit(tmp_path):
    """Every stored transition (obs, action, reward, next obs, terminal flag) equals SB3's."""
    seed, starts = 5, learning_starts_for(PAPER, STEPS)
    batched = BatchedDQN([AgentJob("episodic", "paper", seed, tmp_path / "b", STEPS)])
    batched.learn()
    env = make_grid_env("episodic", "paper")
    env.reset(seed=seed)
    model = DQN(DQNMlpPolicy, env, seed=seed, verbose=0, device="cpu", **PAPER.dqn_kwargs() | {"learning_starts": starts})
    model.learn(STEPS)
    rb, n = model.replay_buffer, model.replay_buffer.pos
    buf = batched.buf
    assert n == STEPS
    assert np.array_equal(rb.observations[:n, 0], buf["obs"][0, :n])
    assert np.array_equal(rb.next_observations[:n, 0], buf["next"][0, :n])
    assert np.array_equal(rb.actions[:n, 0, 0], buf["act"][0, :n])
    assert np.array_equal(rb.rewards[:n, 0], buf["rew"][0, :n])
    assert np.array_equal(rb.dones[:n, 0], buf["done"][0, :n])
    assert np.array_equal(rb.timeouts[:n, 0], buf["timeout"][0, :n])
    assert rb.timeouts[:n, 0].sum() > 0  # the run has time-limit truncations, so that case is covered


def test_gradient_steps_match_sb3_train_on_the_same_replay_data(tmp_path):
    """From one filled buffer and one random state, 30 of our stacked steps equal 30 of DQN.train."""
    seed, n = 11, 600
    env = make_grid_env("non-episodic", "history")
    env.reset(seed=seed)
    model = DQN(DQNMlpPolicy, env, seed=seed, verbose=0, device="cpu", learning_rate=1e-3, learning_starts=n,
                max_grad_norm=0.5)
    model.learn(n)  # fills the buffer, no update yet
    b = BatchedDQN([AgentJob("non-episodic", "history", seed, tmp_path / "b", n,
                             DQNSettings(learning_starts=n, total_timesteps=n, extra={"max_grad_norm": 0.5}))])
    rb = model.replay_buffer
    b.buf = StackedReplay(1, n, rb.observations.shape[-1])
    for name, values in (("obs", rb.observations[:n, 0]), ("next", rb.next_observations[:n, 0]),
                         ("act", rb.actions[:n, 0, 0]), ("rew", rb.rewards[:n, 0]), ("done", rb.dones[:n, 0]),
                         ("timeout", rb.timeouts[:n, 0])):
        b.buf[name][0] = values
    state = np.random.get_state()
    # The stream SB3's buffer samples from (its second, env-index draw included: ours skips that
    # draw, which takes nothing from the stream, so the 30 batches must still be SB3's).
    b.agents[0].rng.set_state(state)
    before = b.params.flat.copy()
    for _ in range(30):
        b.gradient_step(b._sample(n), 1e-3)
    np.random.set_state(state)
    model.train(gradient_steps=30, batch_size=32)
    assert np.abs(b.params.flat - before).max() > 1e-3
    b._save(b.agents[0], 0, b.buf["obs"][0, 0], n, 0.05, 0.0)
    ours = DQN.load(tmp_path / "b" / "model.zip", device="cpu")
    for x, y in zip(_params(ours)[:6], [p.detach() for p in model.q_net.parameters()]):
        assert torch.allclose(x, y, atol=1e-6, rtol=1e-5)
    for i, p in enumerate(model.q_net.parameters()):
        st = model.policy.optimizer.state[p]
        assert torch.allclose(_adam(ours)[i]["exp_avg"], st["exp_avg"], atol=1e-7, rtol=1e-4)
        assert _adam(ours)[i]["step"] == st["step"] == 30


def _jobs(tmp: Path, name: str, steps: int = 1500) -> list[AgentJob]:
    return [AgentJob("episodic", "history", 0, tmp / name / "ep0", steps),
            AgentJob("non-episodic", "history", 3, tmp / name / "ne3", steps),
            AgentJob("episodic", "history", 1, tmp / name / "ep1", steps)]


def test_a_seed_remakes_its_model_byte_for_byte(tmp_path):
    """Two runs of the same jobs: identical parameters, Adam state and probe logs."""
    first = train_agents_batched(_jobs(tmp_path, "one"))
    second = train_agents_batched(_jobs(tmp_path, "two"))
    for a, b in zip(first, second):
        assert a.qlog_path.read_bytes() == b.qlog_path.read_bytes()
        assert _same_model(a.model_path, b.model_path)
    assert first[0].qlog_path.read_bytes() != first[2].qlog_path.read_bytes()  # seeds do differ


def test_an_agent_trained_alone_equals_the_same_agent_in_a_batch(tmp_path):
    """Agent seed 3 alone and beside two others of another task: byte for byte the same."""
    batch = train_agents_batched(_jobs(tmp_path, "batch"))
    assert len(group_jobs(_jobs(tmp_path, "batch"))) == 1  # really one batch of three
    alone = train_agents_batched([AgentJob("non-episodic", "history", 3, tmp_path / "alone", 1500)])[0]
    assert alone.qlog_path.read_bytes() == batch[1].qlog_path.read_bytes()
    assert _same_model(alone.model_path, batch[1].model_path)


def test_logged_estimates_equal_the_per_step_recorder(tmp_path, monkeypatch):
    """The step log's tables are the recorder's own: a per-step recorder fed beside it agrees exactly."""
    from learner.batched.estimates import BatchedEstimates
    from learner.dqn.training_estimates import TrainingEstimatesRecorder

    shadows: dict[int, list] = {}
    original = BatchedEstimates.on_step

    def on_step(self, t, obs, actions, found, ended, q):
        recs = shadows.get(id(self))
        if recs is None:  # one per agent, built as train_agent builds its recorder
            recs = shadows[id(self)] = []
            for rec0 in self.recorders:
                rec = TrainingEstimatesRecorder(rec0.task, rec0.mode, rec0.cells, rec0.bins, self.learning_starts, 0)
                rec.init_callback(rec0.model)
                rec.on_training_start({}, {})
                rec._train_success_net = lambda: None  # the success net is compared elsewhere
                recs.append(rec)
        for k, rec in enumerate(recs):
            m = rec.model
            m.num_timesteps, m._last_obs = t, obs[k:k + 1]
            rec.locals = {"actions": actions[k:k + 1], "infos": [{"found": bool(found[k])}], "dones": [bool(ended[k])]}
            rec.on_step()
        return original(self, t, obs, actions, found, ended, q)

    monkeypatch.setattr(BatchedEstimates, "on_step", on_step)
    # Short runs with a small horizon's worth of episodes, finds and open visits at the end; one
    # agent of each task and mode, and a buffer that wraps.
    settings = DQNSettings(extra={"buffer_size": 700})
    jobs = [AgentJob("episodic", "history", 1, tmp_path / "ep", 1500, settings),
            AgentJob("non-episodic", "history", 2, tmp_path / "ne", 1500, settings)]
    train_agents_batched(jobs)
    (recs,) = shadows.values()
    for job, rec in zip(jobs, recs):
        saved, ref = np.load(job.out / "estimators.npz"), rec.arrays()
        for name in ("keys", "q_extremes", "visits", "successes", "global_q", "base_rate"):
            assert np.array_equal(saved[name], ref[name], equal_nan=True), (job.task, name)
        assert ref["visits"].sum() > 1000 and np.isfinite(ref["q_extremes"]).any()


@pytest.mark.parametrize("p_find, p_end", [(0.01, 0.005), (0.002, 0.0), (0.0, 0.02)])
def test_visit_outcomes_are_the_recorders_horizon_rule(p_find, p_end):
    """Per step, settled and success from the log equal what the recorder's own queue decides."""
    from learner.batched.estimates import visit_outcomes
    from learner.dqn.training_estimates import TrainingEstimatesRecorder

    rng = np.random.default_rng(3)
    total = 5000
    finds, ends = rng.random(total) < p_find, rng.random(total) < p_end
    rec = TrainingEstimatesRecorder("episodic", "paper", 40, 57, 0, 0)
    for i in range(total):  # _on_step's bookkeeping, one key per step
        t = i + 1
        rec.pending.append((t, (t,), 0))
        if finds[i]:
            rec._settle(success=True, now=t)
        elif ends[i]:
            rec._settle(success=False, now=t)
        else:
            rec._expire(t)
    settled, success = visit_outcomes(finds, ends)
    want_settled = np.array([(i + 1,) in rec.visits for i in range(total)])
    want_success = np.array([rec.succ.get((i + 1,), np.zeros(4))[0] > 0 for i in range(total)])
    assert np.array_equal(settled, want_settled) and np.array_equal(success, want_success)
    assert (~settled).sum() > 0 and (success.sum() > 0 or p_find == 0)


@pytest.mark.parametrize("mode", ["paper", "history", "history2"])
def test_grid_batch_steps_exactly_as_the_environments(mode):
    """learner.batched.grid against MailboxSearchEnv.step: observations, rewards, ends and finds, bit for bit."""
    from learner.batched.grid import GridBatch

    def make():
        envs = [make_grid_env(t, mode, reward=r) for t, r in
                (("episodic", None), ("episodic", None), ("non-episodic", None), ("non-episodic", "non-episodic-away"))]
        for i, e in enumerate(envs):
            e.reset(seed=40 + i)
        return envs

    ours, ref = make(), make()
    grid = GridBatch(ours)
    rng = np.random.default_rng(1)
    counts = {"found": 0, "terminated": 0, "truncated": 0, "refused": 0}
    for _ in range(2500):
        # Mostly toward the mailbox (finds, respawns, episode ends), sometimes at random (border refusals).
        # (The second episodic agent walks at random: its episodes reach the time limit.)
        acts = []
        for e, p_toward in zip(ref, (0.6, 0.0, 0.6, 0.3)):
            (n, east), (mn, me) = e.backend.position, e.backend.world.mailbox
            toward = [a for a, ok in enumerate((me < east, me > east, mn > n, mn < n)) if ok] or [0]
            acts.append(int(rng.choice(toward)) if rng.random() < p_toward else int(rng.integers(0, 4)))
        obs, rew, term, trunc, found = grid.step(np.array(acts))
        for k, e in enumerate(ref):
            o, r, te, tr, info = e.step(acts[k])
            assert np.array_equal(o, obs[k]) and r == rew[k] and (te, tr, info["found"]) == (term[k], trunc[k], found[k])
            counts["refused"] += info["refused"]
            if te or tr:
                assert np.array_equal(e.reset()[0], grid.reset(k))
        counts["found"] += int(found.sum())
        counts["terminated"] += int(term.sum())
        counts["truncated"] += int(trunc.sum())
    assert all(v > 5 for v in counts.values()), counts


def test_saved_agent_is_a_normal_sb3_model_the_project_reads(tmp_path):
    """DQN.load, the project's loader and evaluation read it; SB3 can go on training it."""
    from learner.experiments.evaluate import evaluate
    from learner.dqn.model_io import load_agent

    res = train_agents_batched([AgentJob("non-episodic", "paper", 7, tmp_path / "a", 1000)])[0]
    agent = load_agent(tmp_path / "a")
    assert (agent.task, agent.obs_mode) == ("non-episodic", "paper")
    assert type(agent.model.policy) is DQNMlpPolicy
    meta = json.loads((tmp_path / "a" / "train.json").read_text())
    ref_keys = {"task", "obs_mode", "seed", "total_timesteps", "learning_starts", "settings", "probes"}
    assert ref_keys <= meta.keys() and meta["trainer"] == "batched"
    assert _rows(res.qlog_path)[0] == ["step", "episode", "probe", "q_left", "q_right", "q_forward", "q_backward"]
    assert evaluate(agent.model, "non-episodic", "paper", episodes=3).episodes == 3
    model = agent.model
    steps_before = int(_adam(model)[0]["step"])
    assert steps_before == model._n_updates > 0
    env = make_grid_env("non-episodic", "paper")
    model.set_env(env)
    model.learning_starts = 0  # a fresh learn() counts from 0 again: update on every 4th of 40 steps
    model.learn(40)
    assert int(_adam(model)[0]["step"]) == steps_before + 10  # Adam resumed from the saved state


def test_options_it_does_not_implement_are_refused(tmp_path):
    """A DQN option the batched trainer would silently ignore is an error instead."""
    for extra in ({"optimize_memory_usage": True, "replay_buffer_kwargs": {"handle_timeout_termination": False}},
                  {"train_freq": (1, "episode")},
                  {"policy_kwargs": {"activation_fn": torch.nn.Tanh}}):
        with pytest.raises(ValueError, match="batched trainer"):
            BatchedDQN([AgentJob("episodic", "paper", 0, tmp_path / "x", 500, DQNSettings(extra=extra))])


def test_run_all_batched_is_a_drop_in_for_run_all(tmp_path):
    """The reproduce pipeline's per-agent dicts and files, from two worker processes."""
    from learner.experiments.batched_reproduce import run_all_batched
    from learner.experiments.reproduce import plan, summarise

    jobs = plan(tmp_path, [0, 1], ["paper"], 600)
    results = run_all_batched(jobs, n_jobs=2, eval_episodes=4, show_progress=False)
    assert [(r["task"], r["seed"]) for r in results] == [("episodic", 0), ("episodic", 1),
                                                         ("non-episodic", 0), ("non-episodic", 1)]
    for r, j in zip(sorted(results, key=lambda r: r["out"]), sorted(jobs, key=lambda j: str(j.out))):
        assert r["out"] == str(j.out)
        for f in ("model.zip", "qlog.csv", "problog.csv", "train.json"):
            assert (j.out / f).exists()
        assert r["eval"]["episodes"] == 4 and set(r["final"]) == {"bottom_right", "top_left"}
    summary = summarise(results, ["paper"])
    assert set(summary["modes"]["paper"]) == {"episodic", "non-episodic"}


def _structure(value):
    """The nested keys and value types of a result dict (numbers as one type)."""
    if isinstance(value, dict):
        return {k: _structure(v) for k, v in value.items()}
    return "number" if isinstance(value, (int, float)) and not isinstance(value, bool) else type(value).__name__


def test_finish_job_returns_what_run_job_returns(tmp_path):
    """The batched pipeline's per-agent dict and files have run_job's structure (catches drift)."""
    from learner.experiments.batched_reproduce import run_chunk
    from learner.experiments.reproduce import Job, run_job

    ref = run_job(Job("non-episodic", "paper", 1, tmp_path / "sb3", 600), eval_episodes=3)
    ours = run_chunk([Job("non-episodic", "paper", 1, tmp_path / "batched", 600)], eval_episodes=3)[0]
    ref["out"], ours["out"] = "", ""
    assert _structure(ours) == _structure(ref)
    assert ours["final"].keys() == ref["final"].keys()

    def files(root):
        return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())

    assert files(tmp_path / "batched") == files(tmp_path / "sb3")
