"""The training-time success estimates (`estimators.npz`) for agents trained by the batched trainer.

`learner.dqn.train.train_agent` runs `learner.dqn.training_estimates.TrainingEstimatesRecorder` as an
SB3 callback beside the Q-value probes. Here each agent gets that same recorder, fed through the
callback protocol at the same point of every step (after the env step, before the transition is
stored), with the agent's own SB3 model whose Q-network parameters are views of the batched
stack. So its Q extremes, visit memory and success horizon are the recorder's own code. The one
part done differently is its success-network update, which costs as much as a DQN gradient step
and would be paid once per agent. Those networks are stacked and updated together, with the
recorder's own rule: its random stream and batch size, a found reward above half the find
reward, a target of 1 on a find and otherwise P_target(s', greedy(s')) discounted by its
horizon (0 at the episodic time limit), BCE with logits, Adam, and a target copy every
`LEARNED_TARGET_EVERY` updates. `tests/test_learner_batched_trainer.py` compares the resulting
`estimators.npz` with train_agent's, so a change to the recorder's rule shows up there.

The per-step part (Q extremes, visit memory, success horizon) costs the recorder a Python call
per agent and step, about a quarter of a batched run. Here the steps are logged in arrays (state
key, action, find, episode end, the Q extremes of the greedy pass the trainer made anyway) and the
recorder's tables are computed from that log when an agent is saved, by the recorder's own rules
(`visit_outcomes`): a visit is settled by the first find or episode end at most EPISODE_LIMIT - 1 steps
after it (a success if that is a find), expires as a failure EPISODE_LIMIT - 1 steps after it otherwise,
and is left out if training stops first. The tables are then handed to the recorder, whose
`save` writes them, so `estimators.npz` is byte for byte what the per-step recorder wrote.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learner.batched.nets import Adam, Stack, backward
from learner.batched.replay import StackedReplay
from learner.task.observation import distance_bins
from protocol.state import key_width
from learner.dqn.training_estimates import (EPISODE_LIMIT, LEARNED_BATCH, LEARNED_LR, LEARNED_TARGET_EVERY,
                                        TrainingEstimatesRecorder, state_keys)

BLOCK = 4096
"""Steps of observations held before they are turned into state keys (bounds the memory of long runs)."""


class _DeferredRecorder(TrainingEstimatesRecorder):
    """The project's recorder, except that its success-network step is left to `BatchedEstimates`."""

    due = False

    def _train_success_net(self) -> None:
        self.due = True


class BatchedEstimates:
    """One recorder per agent, their success networks stacked."""

    def __init__(self, agents: list, learning_starts: int, total: int) -> None:
        self.recorders: list[_DeferredRecorder] = []
        for a in agents:
            cfg = a.env.backend.config
            # The arguments train_agent gives it, and the callback set-up SB3's learn() would do.
            rec = _DeferredRecorder(a.job.task, a.job.obs_mode, cfg.cells, distance_bins(cfg), learning_starts, a.job.seed)
            rec.init_callback(a.model)
            rec.on_training_start({}, {})
            self.recorders.append(rec)
        shapes = [(lin.in_features, lin.out_features) for lin in self.recorders[0].net.layers]
        n = len(agents)
        self.net, self.target, self.grads = Stack(n, shapes), Stack(n, shapes), Stack(n, shapes)
        for k, rec in enumerate(self.recorders):
            self.net.load_linears(k, list(rec.net.layers))
        self.target.flat[:] = self.net.flat  # the recorder starts its target as a copy of the net
        self.adam = Adam(self.net.flat)
        episodic = np.array([a.job.task == "episodic" for a in agents])
        self.found = np.array([[r.found_threshold] for r in self.recorders], dtype=np.float32)
        self.gamma = np.where(episodic, 1.0, 1.0 - 1.0 / EPISODE_LIMIT).astype(np.float32)[:, None]
        self.episodic = episodic.astype(np.float32)[:, None]
        self.updates = 0
        self._ar = np.arange(n)[:, None]
        self._rows = np.arange(LEARNED_BATCH)[None, :]
        self.learning_starts = learning_starts
        self.train_freq = self.recorders[0].train_freq
        rec0 = self.recorders[0]
        self.width = key_width(rec0.mode)
        d = int(np.prod(agents[0].model.observation_space.shape))
        # The step log: one column per step (t = column + 1).
        self.keys = np.zeros((n, total, self.width), dtype=np.int16)
        self.actions = np.zeros((n, total), dtype=np.int8)
        self.finds = np.zeros((n, total), dtype=bool)
        self.ends = np.zeros((n, total), dtype=bool)
        self.q_lo = np.zeros((n, total), dtype=np.float32)
        self.q_hi = np.zeros((n, total), dtype=np.float32)
        self._block = np.zeros((n, BLOCK, d), dtype=np.float32)
        self.steps = 0
        self._keyed = 0
        """Steps whose observations are already state keys."""

    def on_step(self, t: int, obs: np.ndarray, actions: np.ndarray, found: np.ndarray, ended: np.ndarray,
                q: np.ndarray | None) -> bool:
        """Log step t of every agent (obs: the observations the actions were taken in, q: the Q-values
        there, from the trainer's greedy pass, needed once learning has started); True if the nets are due."""
        i = t - 1
        self._block[:, i % BLOCK] = obs
        self.actions[:, i] = actions
        self.finds[:, i] = found
        self.ends[:, i] = ended
        if t > self.learning_starts:
            self.q_lo[:, i] = q.min(axis=1)
            self.q_hi[:, i] = q.max(axis=1)
        self.steps = t
        if t % BLOCK == 0:
            self._keys_until(t)
        return t > self.learning_starts and t % self.train_freq == 0

    def _keys_until(self, t: int) -> None:
        """The logged observations of steps `_keyed + 1 .. t` (one block at most) as state keys."""
        start = self._keyed
        if t <= start:
            return
        rec, n = self.recorders[0], len(self.recorders)
        obs = self._block[:, :t - start].reshape(n * (t - start), -1)
        self.keys[:, start:t] = state_keys(obs, rec.mode, rec.cells, rec.bins).reshape(n, t - start, self.width)
        self._keyed = t

    def _tables(self, k: int) -> None:
        """Give recorder k the tables its per-step `_on_step` would have built from the logged steps."""
        self._keys_until(self.steps)
        rec, total = self.recorders[k], self.steps
        keys, acts = self.keys[k, :total], self.actions[k, :total].astype(np.int64)
        counted, success = visit_outcomes(self.finds[k, :total], self.ends[k, :total])
        rec.visits, rec.succ = {}, {}
        if counted.any():
            uniq, inv = np.unique(keys[counted], axis=0, return_inverse=True)
            vis = np.zeros((len(uniq), 4), dtype=np.int64)
            suc = np.zeros_like(vis)
            np.add.at(vis, (inv.ravel(), acts[counted]), 1)
            np.add.at(suc, (inv.ravel(), acts[counted]), success[counted].astype(np.int64))
            for j, key in enumerate(map(tuple, uniq.tolist())):
                rec.visits[key], rec.succ[key] = vis[j], suc[j]
        learnt = np.arange(total) + 1 > self.learning_starts
        rec.q_ext = {}
        if learnt.any():
            lo, hi = self.q_lo[k, :total][learnt], self.q_hi[k, :total][learnt]
            uniq, inv = np.unique(keys[learnt], axis=0, return_inverse=True)
            q_min = np.full(len(uniq), np.inf, dtype=np.float32)
            q_max = np.full(len(uniq), -np.inf, dtype=np.float32)
            np.minimum.at(q_min, inv.ravel(), lo)
            np.maximum.at(q_max, inv.ravel(), hi)
            rec.q_ext = {key: [float(a), float(b)] for key, a, b in zip(map(tuple, uniq.tolist()), q_min, q_max)}
            rec.global_q = [float(lo.min()), float(hi.max())]

    def train(self, size: int, q_net: Stack, buf: StackedReplay) -> None:
        """The recorders' success-network update for all agents, from their buffers' first `size` rows."""
        if size < LEARNED_BATCH:
            return
        idx = np.stack([rec.rng.integers(0, size, size=LEARNED_BATCH) for rec in self.recorders])
        ar, rows = self._ar, self._rows
        obs, nxt, act, rew, done, timeout = buf.sample(ar, idx)
        done = done * (1 - timeout)
        found = (rew > self.found).astype(np.float32)
        greedy = q_net.forward(nxt).argmax(axis=2)
        p_next = _sigmoid(self.target.forward(nxt)[ar, rows, greedy])
        limit = timeout * self.episodic  # the episodic time limit: the search failed there
        target = np.clip(found + (1 - found) * (1 - done) * (1 - limit) * self.gamma * p_next, 0.0, 1.0)
        inputs: list[np.ndarray] = []
        logits = self.net.forward(obs, inputs)
        g = np.zeros_like(logits)
        # d/dx of binary_cross_entropy_with_logits, mean over the batch: (sigmoid(x) - target) / batch.
        g[ar, rows, act] = (_sigmoid(logits[ar, rows, act]) - target) * np.float32(1.0 / LEARNED_BATCH)
        backward(self.net, inputs, g, self.grads)
        self.adam.step(self.net.flat, self.grads.flat, LEARNED_LR)
        self.updates += 1
        if self.updates % LEARNED_TARGET_EVERY == 0:
            self.target.flat[:] = self.net.flat

    def save(self, k: int, out: Path) -> Path:
        """Agent k's estimators.npz, written by its recorder with the logged tables and the batched success network."""
        self._tables(k)
        rec = self.recorders[k]
        rec.updates = self.updates
        self.net.store_linears(k, list(rec.net.layers))
        self.target.store_linears(k, list(rec.target.layers))
        return rec.save(out)


def visit_outcomes(finds: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per logged step: (settled, success) by the recorder's horizon rule (see the module docstring)."""
    total = len(finds)
    idx = np.arange(total)
    # The first find or episode end at or after each step (total where there is none).
    nxt = np.where(finds | ends, idx, total)
    nxt = np.minimum.accumulate(nxt[::-1])[::-1]
    by_event = (nxt < total) & (nxt - idx <= EPISODE_LIMIT - 1)
    success = by_event & finds[np.minimum(nxt, total - 1)]
    return by_event | (idx + EPISODE_LIMIT - 1 <= total - 1), success


def _sigmoid(x: np.ndarray) -> np.ndarray:
    # The tanh form cannot overflow (1 / (1 + exp(-x)) warns for large negative logits).
    return np.float32(0.5) * (np.float32(1.0) + np.tanh(np.float32(0.5) * x))
