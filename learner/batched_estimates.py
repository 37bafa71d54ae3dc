"""The training-time success estimates (`estimators.npz`) for agents trained by the batched trainer.

`learner.train.train_agent` runs `learner.training_estimates.TrainingEstimatesRecorder` as an
SB3 callback beside the Q-value probes. Here each agent gets that same recorder, fed through the
callback protocol at the same point of every step (after the env step, before the transition is
stored), with the agent's own SB3 model whose Q-network parameters are views of the batched
stack. So its Q extremes, visit memory and success horizon are the recorder's own code. The one
part done differently is its success-network update, which costs as much as a DQN gradient step
and would be paid once per agent. Those networks are stacked and updated together, with the
recorder's own rule: its random stream and batch size, a found reward above half the find
reward, a target of 1 on a find and otherwise P_target(s', greedy(s')) discounted by its
horizon (0 at the episodic time limit), BCE with logits, Adam, and a target copy every
`LEARNED_TARGET_EVERY` updates. `tests/test_batched_trainer.py` compares the resulting
`estimators.npz` with train_agent's, so a change to the recorder's rule shows up there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learner.batched_nets import Adam, Stack, backward
from learner.observation import distance_bins
from learner.training_estimates import HORIZON, LEARNED_BATCH, LEARNED_LR, LEARNED_TARGET_EVERY, TrainingEstimatesRecorder


class _DeferredRecorder(TrainingEstimatesRecorder):
    """The project's recorder, except that its success-network step is left to `BatchedEstimates`."""

    due = False

    def _train_success_net(self) -> None:
        self.due = True


class BatchedEstimates:
    """One recorder per agent, their success networks stacked."""

    def __init__(self, agents: list, learning_starts: int) -> None:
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
        self.gamma = np.where(episodic, 1.0, 1.0 - 1.0 / HORIZON).astype(np.float32)[:, None]
        self.episodic = episodic.astype(np.float32)[:, None]
        self.updates = 0
        self._ar = np.arange(n)[:, None]
        self._rows = np.arange(LEARNED_BATCH)[None, :]

    def on_step(self, t: int, models: list, obs: np.ndarray, actions: np.ndarray, infos: list, ended: list[bool]) -> bool:
        """Every recorder's step (obs: the observations the actions were taken in); True if the nets are due."""
        for k, rec in enumerate(self.recorders):
            m = models[k]
            m.num_timesteps = t
            m._last_obs = obs[k:k + 1]
            rec.locals = {"actions": actions[k:k + 1], "infos": [infos[k]], "dones": [ended[k]]}
            rec.on_step()
        due = [rec.due for rec in self.recorders]
        if any(due) and not all(due):
            raise RuntimeError("the recorders of one batch fell out of step")
        for rec in self.recorders:
            rec.due = False
        return all(due)

    def train(self, size: int, q_net: Stack, buf: dict[str, np.ndarray]) -> None:
        """The recorders' success-network update for all agents, from their buffers' first `size` rows."""
        if size < LEARNED_BATCH:
            return
        idx = np.stack([rec.rng.integers(0, size, size=LEARNED_BATCH) for rec in self.recorders])
        ar, rows = self._ar, self._rows
        obs, nxt = buf["obs"][ar, idx], buf["next"][ar, idx]
        act, rew = buf["act"][ar, idx], buf["rew"][ar, idx]
        timeout = buf["timeout"][ar, idx]
        done = buf["done"][ar, idx] * (1 - timeout)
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
        """Agent k's estimators.npz, written by its recorder with the batched success network in it."""
        rec = self.recorders[k]
        rec.updates = self.updates
        self.net.store_linears(k, list(rec.net.layers))
        self.target.store_linears(k, list(rec.target.layers))
        return rec.save(out)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    # The tanh form cannot overflow (1 / (1 + exp(-x)) warns for large negative logits).
    return np.float32(0.5) * (np.float32(1.0) + np.tanh(np.float32(0.5) * x))
