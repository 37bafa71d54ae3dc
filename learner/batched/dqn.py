"""Several DQN agents trained at once: SB3's DQN, step for step, with the agents' networks stacked.

The paper's protocol trains 2 tasks x 5 agents. One SB3 agent spends most of its time in
per-call overheads: ~6 300 gradient steps of a 64x64 MLP on 32 samples, each a few dozen tiny
torch dispatches plus the optimiser walk. Here the agents of a batch run in lockstep and every
gradient step is one stacked computation over a leading agent axis (numpy `matmul` over
`(agents, rows, cols)` stacks; Adam and clipping are elementwise or per agent, so each agent's
update stays its own).

What is kept from `stable_baselines3.DQN` (read from a real `DQN` object built per agent
exactly as `learner.dqn.train.train_agent` builds it, so defaults cannot drift):
- the initial weights (the DQN's own seeded construction), the environment
  (`learner.task.grid_env.make_grid_env`, stepped as SB3's `DummyVecEnv` steps it, auto-reset included),
- the random streams: SB3 draws epsilon and the replay indices from numpy's global generator
  seeded with the seed, and random actions from the seeded action space; here each agent has a
  `RandomState(seed)` (the same Mersenne Twister stream) and its own seeded action space, so agent
  k's run depends on its seed only, never on which agents share the batch,
- the schedule: random actions before `learning_starts`, then epsilon-greedy with SB3's
  `LinearSchedule`; a gradient step after every `train_freq` steps once past `learning_starts`;
  the target network copied every `target_update_interval` steps (polyak with `tau`),
- the update: one replay buffer per agent (timeouts are not terminal, as SB3 handles them), the
  TD target from the target network's max, the Huber loss (smooth L1, mean over the batch), the
  gradient norm clipped per agent to `max_grad_norm`, torch's single-tensor Adam arithmetic,
- the probe log of `learner.dqn.probes.QProbeCallback` (same rows, same `qlog.csv`), and the
  training-time success estimates of `learner.dqn.training_estimates` (`learner.batched.estimates`).

The results are saved per agent as `train_agent` saves them: `model.zip` (a normal SB3 DQN with
`learner.policy.DQNMlpPolicy`, its Adam state included, so `DQN.load` and the rest of the
project read it unchanged), `qlog.csv`, `estimators.npz` and `train.json`.

Not bit-identical to SB3: stacked BLAS calls round differently from torch's per-layer kernels in
the last bits, and those differences grow over a run like any chaotic system's. Equivalence is
therefore shown statistically (`docs/batched-trainer.md`), plus exactly where it can be: the
trajectory before learning starts, and a gradient step from the same replay data.
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol, Sequence

import numpy as np
import torch

from learner.batched.estimates import BatchedEstimates
from learner.batched.grid import GridBatch
from learner.batched.nets import Adam, Stack, backward, clip_per_agent
from learner.batched.replay import StackedReplay
from learner.batched.support import check_supported as _check_supported
from learner.batched.support import mlp_shapes as _mlp_shapes
from learner.dqn.config import PROBE_INTERVAL, DQNSettings, learning_starts_for
from learner.task.grid_env import make_grid_env
from learner.policy import DQNMlpPolicy
from learner.dqn.probes import default_probes, probe_observations, write_qlog
from learner.dqn.jobs import Job
from learner.dqn.train import TrainResult, cpu_model
from protocol.state import check_mode
from protocol.tasks import check_task

TRAINER_NAME = "batched"
"""Written to train.json as `trainer`, beside the fields `train_agent` writes."""


class JobLike(Protocol):
    """What a job needs (`learner.dqn.jobs.Job` and `AgentJob` both have it)."""

    task: str
    obs_mode: str
    seed: int
    out: Path
    steps: int | None
    settings: DQNSettings


AgentJob = Job
"""One agent to train: the reproduction's own job record."""


def _group_key(job: JobLike) -> tuple:
    # Agents step in lockstep, so a batch shares the observation size, the run length and every
    # DQN setting; seeds and tasks may differ.
    total = job.steps if job.steps is not None else job.settings.total_timesteps
    return (job.obs_mode, total, learning_starts_for(job.settings, job.steps),
            json.dumps(job.settings.as_dict(), sort_keys=True, default=repr))


def group_jobs(jobs: Sequence[JobLike]) -> list[list[int]]:
    """Indices of the jobs that can share one batch, in first-seen order."""
    groups: dict[tuple, list[int]] = {}
    for i, job in enumerate(jobs):
        groups.setdefault(_group_key(job), []).append(i)
    return list(groups.values())


def train_agents_batched(jobs: Sequence[JobLike], progress: Callable[[int], None] | None = None,
                         threads: int = 1, max_batch: int | None = None) -> list[TrainResult]:
    """Train every job (batched where compatible); save model.zip, qlog.csv, train.json per agent.

    Returns one `learner.dqn.train.TrainResult` per job, in the jobs' order. `progress(n)` is called
    with the number of agent steps done, every 500 steps as `train_agent` does. Each agent's
    result depends only on its own job, not on the batch it trained in (`max_batch` splits
    large groups, e.g. to bound memory).
    """
    torch.set_num_threads(threads)
    results: list[TrainResult | None] = [None] * len(jobs)
    for idx in group_jobs(jobs):
        size = max_batch or len(idx)
        for start in range(0, len(idx), size):
            part = idx[start:start + size]
            for i, res in zip(part, BatchedDQN([jobs[i] for i in part]).learn(progress)):
                results[i] = res
    return results  # type: ignore[return-value]


@dataclass
class _Agent:
    """Per-agent state that is not stacked: its env, its SB3 model, its generators, its log."""

    job: JobLike
    env: object
    model: object
    rng: np.random.RandomState
    probes: tuple
    probe_obs: np.ndarray
    rows: list = field(default_factory=list)
    episodes: int = 0


class BatchedDQN:
    """A batch of agents sharing settings and run length, trained in lockstep (see module docstring)."""

    def __init__(self, jobs: Sequence[JobLike]) -> None:
        if not jobs:
            raise ValueError("no jobs")
        keys = {_group_key(j) for j in jobs}
        if len(keys) != 1:
            raise ValueError("a batch needs one observation mode, run length and settings; use train_agents_batched")
        from stable_baselines3 import DQN

        first = jobs[0]
        self.total = first.steps if first.steps is not None else first.settings.total_timesteps
        self.learning_starts = learning_starts_for(first.settings, first.steps)
        self.agents: list[_Agent] = []
        for job in jobs:
            check_task(job.task)
            check_mode(job.obs_mode)
            # Built exactly as train_agent builds it: the same seeded initial weights, action space
            # and environment state, and every DQN default read from the object itself.
            env = make_grid_env(job.task, job.obs_mode, reward=getattr(job, "reward", None),
                                noise=getattr(job, "noise", None))
            env.reset(seed=job.seed)
            kwargs = job.settings.dqn_kwargs() | {"learning_starts": self.learning_starts}
            model = DQN(DQNMlpPolicy, env, seed=job.seed, verbose=0, device="cpu", **kwargs)
            _check_supported(model)
            probes = default_probes(env.backend.config)
            self.agents.append(_Agent(job, env, model, np.random.RandomState(job.seed), probes,
                                      probe_observations(probes, job.obs_mode, env.backend.config)))
        m0 = self.agents[0].model
        self.batch_size = int(m0.batch_size)
        self.gamma = float(m0.gamma)
        self.tau = float(m0.tau)
        self.train_freq = int(m0.train_freq.frequency)
        self.gradient_steps = int(m0.gradient_steps)
        self.target_update = max(int(m0.target_update_interval), 1)  # one env: // n_envs is a no-op
        self.max_grad_norm = float(m0.max_grad_norm)
        self.exploration_schedule = m0.exploration_schedule
        self.lr_schedule = m0.lr_schedule
        self.buffer_size = int(m0.buffer_size)

        shapes = _mlp_shapes(m0)
        n = len(self.agents)
        self.params, self.target, self.grads = Stack(n, shapes), Stack(n, shapes), Stack(n, shapes)
        for k, a in enumerate(self.agents):
            linears = [m for m in a.model.q_net.q_net if isinstance(m, torch.nn.Linear)]
            self.params.load_linears(k, linears)
            # The model's Q-network becomes a view of its slice: whatever reads it during training
            # (the training-estimates recorder) sees the current weights without a copy.
            self.params.alias_linears(k, linears)
            # SB3's replay buffer is not used (ours is stacked); it is excluded from the zip anyway.
            a.model.replay_buffer = None
        self.target.flat[:] = self.params.flat
        group = m0.policy.optimizer.param_groups[0]
        self.adam = Adam(self.params.flat, group["betas"], group["eps"])
        self.estimates = BatchedEstimates(self.agents, self.learning_starts,
                                          -(-self.total // self.train_freq) * self.train_freq)
        self.n_updates = 0
        from learner.dqn.tensorboard_log import BatchedBoard

        self.board = BatchedBoard([getattr(a.job, "tensorboard", None) for a in self.agents],
                                  [a.job.task == "episodic" for a in self.agents])
        self.last_loss: np.ndarray | None = None
        self._ar = np.arange(n)[:, None]
        self._rows = np.arange(self.batch_size)[None, :]

    # -- the update --------------------------------------------------------------------------

    def _sample(self, upper: int) -> np.ndarray:
        """(A, batch) replay indices, drawn per agent as SB3's ReplayBuffer.sample draws them."""
        inds = np.empty((len(self.agents), self.batch_size), dtype=np.int64)
        for k, a in enumerate(self.agents):
            inds[k] = a.rng.randint(0, upper, size=self.batch_size)
            # SB3 then draws the env index with randint(0, high=1): with one env a range of one
            # value, for which numpy's legacy generator returns the low end without drawing, so
            # the stream stays SB3's without the call (tests/test_learner_batched_trainer.py checks it).
        return inds

    def gradient_step(self, inds: np.ndarray, lr: float) -> None:
        """One DQN update of every agent on its own replay rows `inds` (A, batch)."""
        ar, rows = self._ar, self._rows
        obs, nxt, act, rew, done, timeout = self.buf.sample(ar, inds)
        # SB3 samples dones * (1 - timeouts): a time-limit truncation still bootstraps.
        done = done * (1 - timeout)
        # TD target, as SB3: r + (1 - done) * gamma * max_a Q_target(s', a).
        next_q = self.target.forward(nxt).max(axis=2)
        target = rew + (1 - done) * np.float32(self.gamma) * next_q
        inputs: list[np.ndarray] = []
        q = self.params.forward(obs, inputs)
        diff = q[ar, rows, act] - target
        if self.board.active:  # train/loss for TensorBoard; only computed when someone reads it
            from learner.dqn.tensorboard_log import huber_per_agent

            self.last_loss = huber_per_agent(diff)
        # d/dq of smooth_l1_loss (beta 1, mean over the batch): the clipped difference / batch.
        g = np.zeros_like(q)
        g[ar, rows, act] = np.clip(diff, -1.0, 1.0) * np.float32(1.0 / self.batch_size)
        backward(self.params, inputs, g, self.grads)
        clip_per_agent(self.grads.flat, self.max_grad_norm)
        self.adam.step(self.params.flat, self.grads.flat, lr)
        self.n_updates += 1

    def _update_target(self) -> None:
        if self.tau == 1.0:
            self.target.flat[:] = self.params.flat
        else:  # polyak_update: target * (1 - tau) + tau * param
            self.target.flat *= np.float32(1 - self.tau)
            self.target.flat += np.float32(self.tau) * self.params.flat

    # -- the run -----------------------------------------------------------------------------

    def learn(self, progress: Callable[[int], None] | None = None) -> list[TrainResult]:
        """Run every agent's whole training in lockstep, then save them; one TrainResult per agent."""
        agents, n = self.agents, len(self.agents)
        d = agents[0].model.observation_space.shape[0]
        # SB3's learn loop collects whole rollouts of train_freq steps until it has `total`.
        run = -(-self.total // self.train_freq) * self.train_freq
        cap = min(self.buffer_size, run)
        # One replay buffer per agent, stacked, with SB3's fields (dones and timeouts kept apart).
        self.buf = StackedReplay(n, cap, d)
        pos, full = 0, False
        probe_obs = np.stack([a.probe_obs for a in agents])
        episodic = np.array([a.job.task == "episodic" for a in agents])
        start = self.learning_starts
        # SB3's _setup_learn resets the VecEnv with the seed (train_agent had reset it already).
        obs = np.stack([a.env.reset(seed=a.job.seed)[0] for a in agents])
        envs = [a.env for a in agents]
        grid = GridBatch(envs) if GridBatch.supports(envs) else None
        actions = np.zeros(n, dtype=np.int64)
        step = {"rew": np.zeros(n, dtype=np.float32), "done": np.zeros(n, dtype=np.float32),
                "timeout": np.zeros(n, dtype=np.float32), "next": np.empty_like(obs)}
        found = np.zeros(n, dtype=bool)
        q_obs = None
        exploration = 0.0  # DQN.__init__'s value, used if learning starts at step 0
        progress_remaining = 1.0
        t = 0
        while t < self.total:
            for _ in range(self.train_freq):
                if t < start:
                    for k, a in enumerate(agents):
                        actions[k] = a.model.action_space.sample()
                else:
                    # Also the Q-values the training-estimates log takes its extremes from (the same
                    # network and observation; the stacked pass gives the recorder's bits exactly).
                    q_obs = self.params.forward(obs[:, None, :])[:, 0, :]
                    greedy = q_obs.argmax(axis=1)
                    for k, a in enumerate(agents):
                        # DQN.predict: one uniform draw from the (per-agent) global stream per step.
                        actions[k] = a.model.action_space.sample() if a.rng.rand() < exploration else greedy[k]
                if grid is not None:
                    new_obs, ended = self._grid_step(grid, actions, step, found)
                else:
                    new_obs, ended = self._env_step(actions, step, found)
                t += 1
                # The callbacks of train_agent, at this point of SB3's step (after the env step,
                # before the transition is stored), with the network as it is now.
                # QProbeCallback: episodic agents after each episode, the others every
                # PROBE_INTERVAL steps, both from the start of learning.
                if t >= start:
                    due = [k for k in range(n) if ended[k] and episodic[k]]
                    if t % PROBE_INTERVAL == 0:
                        due += [k for k in range(n) if not episodic[k]]
                    if due:
                        q = self.params.forward(probe_obs)
                        for k in sorted(due):
                            self._log(agents[k], t, q[k])
                if self.estimates.on_step(t, obs, actions, found, ended, q_obs):
                    self.estimates.train(cap if full else pos, self.params, self.buf)
                if progress is not None and t % 500 == 0:
                    progress(500 * n)
                self.buf["obs"][:, pos] = obs
                self.buf["act"][:, pos] = actions
                for name, values in step.items():
                    self.buf[name][:, pos] = values
                pos += 1
                if pos == cap:
                    full, pos = True, 0
                obs = new_obs
                progress_remaining = 1.0 - float(t) / float(self.total)
                if t % self.target_update == 0:
                    self._update_target()
                exploration = self.exploration_schedule(progress_remaining)
                if self.board.active:
                    self.board.step(t, step["rew"], ended, found, exploration, self.last_loss,
                                    self.lr_schedule(progress_remaining))
            if t > start:
                lr = self.lr_schedule(progress_remaining)
                steps = self.gradient_steps if self.gradient_steps >= 0 else self.train_freq
                for _ in range(steps):
                    self.gradient_step(self._sample(cap if full else pos), lr)
        self.board.close()
        return [self._save(a, k, obs[k], t, exploration, progress_remaining) for k, a in enumerate(agents)]

    def _env_step(self, actions: np.ndarray, step: dict, found: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every agent's env.step, as SB3's DummyVecEnv steps it; (observations to go on from, episode ends)."""
        n = len(self.agents)
        new_obs = np.empty_like(step["next"])
        ended = np.zeros(n, dtype=bool)
        for k, a in enumerate(self.agents):
            o, r, terminated, truncated, info = a.env.step(actions[k])
            found[k] = info["found"]
            step["rew"][k] = r
            # As DummyVecEnv and SB3's buffer: done = terminated or truncated, and a
            # timeout flag for a truncation that did not also terminate.
            step["done"][k] = terminated or truncated
            step["timeout"][k] = truncated and not terminated
            step["next"][k] = o
            if terminated or truncated:
                ended[k] = True
                a.episodes += 1
                o, _ = a.env.reset()  # DummyVecEnv's auto-reset: no seed, the env's own stream
            new_obs[k] = o
        return new_obs, ended

    def _grid_step(self, grid: GridBatch, actions: np.ndarray, step: dict, found: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`_env_step` for grid agents, all at once (learner.batched.grid)."""
        nxt, rew, terminated, truncated, found[:] = grid.step(actions)
        ended = terminated | truncated
        step["rew"][:] = rew
        step["done"][:] = ended
        step["timeout"][:] = truncated & ~terminated
        step["next"][:] = nxt
        new_obs = nxt.copy()
        for k in np.flatnonzero(ended):
            self.agents[k].episodes += 1
            new_obs[k] = grid.reset(k)
        return new_obs, ended

    def _log(self, agent: _Agent, t: int, q: np.ndarray) -> None:
        for probe, row in zip(agent.probes, q):
            agent.rows.append((t, agent.episodes, probe.name, *map(float, row)))

    def _save(self, a: _Agent, k: int, last_obs: np.ndarray, t: int, exploration: float,
              progress_remaining: float) -> TrainResult:
        """Write agent k's weights and Adam state into its SB3 model; save model.zip, qlog.csv, train.json."""
        model, job = a.model, a.job
        linears = [m for m in model.q_net.q_net if isinstance(m, torch.nn.Linear)]
        target_linears = [m for m in model.q_net_target.q_net if isinstance(m, torch.nn.Linear)]
        self.params.store_linears(k, linears)
        self.target.store_linears(k, target_linears)
        opt = model.policy.optimizer
        if self.adam.steps:
            state = {}
            pairs = zip(self.params.slice_tensors(self.adam.exp_avg[k]), self.params.slice_tensors(self.adam.exp_avg_sq[k]))
            for i, (m_, v_) in enumerate(pairs):  # the optimiser's parameter order: weight, bias per layer
                state[i] = {"step": torch.tensor(float(self.adam.steps), dtype=torch.float32), "exp_avg": m_, "exp_avg_sq": v_}
            sd = opt.state_dict()
            sd["state"] = state
            opt.load_state_dict(sd)
        for g in opt.param_groups:
            g["lr"] = self.lr_schedule(progress_remaining)
        # What SB3's learn() leaves on the model, so the saved zip reads like one of its own.
        model.num_timesteps = t
        model._total_timesteps = self.total
        model._episode_num = a.episodes
        model._n_calls = t
        model._n_updates = self.n_updates
        model.exploration_rate = exploration
        model._current_progress_remaining = progress_remaining
        model._last_obs = last_obs[None].copy()
        model._last_episode_starts = np.zeros(1, dtype=bool)
        model.ep_info_buffer = deque(maxlen=model._stats_window_size)
        model.ep_success_buffer = deque(maxlen=model._stats_window_size)
        out = Path(job.out)
        out.mkdir(parents=True, exist_ok=True)
        model_path = out / "model.zip"
        model.save(model_path)
        write_qlog(out / "qlog.csv", a.rows)
        self.estimates.save(k, out)
        meta = {"task": job.task, "obs_mode": job.obs_mode, "reward": a.env.reward, "seed": job.seed,
                "total_timesteps": self.total,
                "learning_starts": self.learning_starts, "settings": job.settings.as_dict(),
                "probes": [p.__dict__ for p in a.probes], "cpu": cpu_model(), "trainer": TRAINER_NAME}
        if getattr(job, "noise", None) is not None:
            meta["noise"] = job.noise.as_dict()  # the belief then weighs readings by their likelihood
        (out / "train.json").write_text(json.dumps(meta, indent=2))
        return TrainResult(model_path, out / "qlog.csv", a.rows)
