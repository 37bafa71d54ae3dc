"""What the training run itself knows about success, recorded beside the model (`estimators.npz`).

Three of the success estimators need the agent's training, not just its final network:
- `paper-training`: eq. 3 with each state's Q extremes over the training history (from the
  first gradient step on; the untrained network's values before it are noise, not history);
- `memory` (Cruz et al., 2021): per (state, action), how many times the agent was there in
  training and how many of those visits were followed by a find within the success horizon
  (episodic: before the episode ended; non-episodic: within 150 steps);
- `learned` (Cruz et al., 2021): a success network P(s, a) trained alongside Q by temporal
  differences on the replay buffer: target = 1 on a find, else P(s', greedy(s')) (0 at the
  episodic time limit), with a horizon discount of 1 - 1/150 in the non-episodic task.

The recorder draws its replay samples and initial weights from its own generators and never
touches the training's random streams, so a seed trains the same agent with or without it
(a test checks the parameters are identical).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from learner.policy import numpy_forward
from flightsim.grid import EPISODE_LIMIT
from learner.task.observation import state_key, state_keys  # noqa: F401  (state_keys re-exported)
from learner.task.rewards import REWARDS
from protocol.actions import N_ACTIONS
from protocol.state import key_width

ESTIMATORS_FILE = "estimators.npz"
LEARNED_HIDDEN = 64
LEARNED_LR = 1e-3
LEARNED_TARGET_EVERY = 1000
LEARNED_BATCH = 32


class _SuccessNet(torch.nn.Module):
    """P(success | s, a) for the four actions: a 64x64 MLP with a sigmoid, as small as the Q-network."""

    def __init__(self, n_in: int, rng: np.random.Generator) -> None:
        super().__init__()
        sizes = [n_in, LEARNED_HIDDEN, LEARNED_HIDDEN, N_ACTIONS]
        self.layers = torch.nn.ModuleList()
        for a, b in zip(sizes[:-1], sizes[1:]):
            lin = torch.nn.Linear(a, b)
            bound = 1.0 / np.sqrt(a)  # torch's default init, drawn from our own generator
            with torch.no_grad():
                lin.weight.copy_(torch.from_numpy(rng.uniform(-bound, bound, (b, a)).astype(np.float32)))
                lin.bias.copy_(torch.from_numpy(rng.uniform(-bound, bound, b).astype(np.float32)))
            self.layers.append(lin)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for i, lin in enumerate(self.layers):
            x = lin(x)
            if i < len(self.layers) - 1:
                x = torch.relu(x)
        return x  # logits

    def numpy_layers(self) -> dict[str, np.ndarray]:
        """The weights as arrays (W as in x @ W)."""
        out = {}
        for i, lin in enumerate(self.layers):
            out[f"learned_w{i}"] = lin.weight.detach().numpy().T.copy()
            out[f"learned_b{i}"] = lin.bias.detach().numpy().copy()
        return out


class TrainingEstimatesRecorder(BaseCallback):
    """SB3 callback that records the Q extremes, the visit memory and trains the success network."""

    def __init__(self, task: str, mode: str, cells: int, bins: int, learning_starts: int, seed: int,
                 train_freq: int = 4) -> None:
        super().__init__()
        self.task, self.mode, self.cells, self.bins = task, mode, cells, bins
        self.learning_starts, self.train_freq = learning_starts, train_freq
        self.rng = np.random.default_rng([seed, 0x5EED])
        self.found_threshold = REWARDS[task].found / 2
        self.q_ext: dict[tuple, list[float]] = {}
        self.visits: dict[tuple, np.ndarray] = {}
        self.succ: dict[tuple, np.ndarray] = {}
        self.pending: deque[tuple[int, tuple, int]] = deque()
        self.net: _SuccessNet | None = None
        self.target: _SuccessNet | None = None
        self.opt: torch.optim.Optimizer | None = None
        self.global_q = [np.inf, -np.inf]
        self.updates = 0

    def _on_training_start(self) -> None:
        n_in = int(np.prod(self.model.observation_space.shape))
        self.net = _SuccessNet(n_in, self.rng)
        self.target = _SuccessNet(n_in, self.rng)
        self.target.load_state_dict(self.net.state_dict())
        self.opt = torch.optim.Adam(self.net.parameters(), lr=LEARNED_LR)

    def _on_step(self) -> bool:
        obs = np.asarray(self.model._last_obs)  # the observation the action was taken in
        action = int(np.asarray(self.locals["actions"]).ravel()[0])
        info = self.locals["infos"][0]
        done = bool(np.asarray(self.locals["dones"]).ravel()[0])
        t = self.num_timesteps
        key = state_key(obs, self.mode, self.cells, self.bins)
        if t > self.learning_starts:
            layers = self.model.policy._numpy_layers()
            q = numpy_forward(layers, obs.reshape(1, -1))[0] if layers is not None else \
                self.model.q_net(torch.as_tensor(obs.reshape(1, -1))).detach().numpy()[0]
            lo, hi = float(q.min()), float(q.max())
            ext = self.q_ext.get(key)
            self.q_ext[key] = [min(ext[0], lo), max(ext[1], hi)] if ext else [lo, hi]
            self.global_q = [min(self.global_q[0], lo), max(self.global_q[1], hi)]
        self.pending.append((t, key, action))
        found = bool(info.get("found", False))
        if found:
            self._settle(success=True, now=t)
        elif done:
            self._settle(success=False, now=t)
        else:
            self._expire(t)
        if t > self.learning_starts and t % self.train_freq == 0:
            self._train_success_net()
        return True

    def _count(self, key: tuple, action: int, success: bool) -> None:
        v = self.visits.setdefault(key, np.zeros(N_ACTIONS, dtype=np.int64))
        s = self.succ.setdefault(key, np.zeros(N_ACTIONS, dtype=np.int64))
        v[action] += 1
        s[action] += int(success)

    def _settle(self, success: bool, now: int) -> None:
        for t, key, a in self.pending:
            self._count(key, a, success and now - t < EPISODE_LIMIT)
        self.pending.clear()

    def _expire(self, now: int) -> None:
        while self.pending and now - self.pending[0][0] >= EPISODE_LIMIT - 1:
            _, key, a = self.pending.popleft()
            self._count(key, a, False)

    def _train_success_net(self) -> None:
        rb = self.model.replay_buffer
        size = rb.buffer_size if rb.full else rb.pos
        if size < LEARNED_BATCH:
            return
        idx = self.rng.integers(0, size, size=LEARNED_BATCH)
        obs = torch.as_tensor(rb.observations[idx, 0].reshape(LEARNED_BATCH, -1), dtype=torch.float32)
        nxt = torch.as_tensor(rb.next_observations[idx, 0].reshape(LEARNED_BATCH, -1), dtype=torch.float32)
        act = torch.as_tensor(rb.actions[idx, 0].reshape(-1).astype(np.int64))
        rew = rb.rewards[idx, 0]
        timeout = rb.timeouts[idx, 0]
        done = rb.dones[idx, 0] * (1 - timeout)
        found = torch.as_tensor((rew > self.found_threshold).astype(np.float32))
        done_t = torch.as_tensor(done.astype(np.float32))
        with torch.no_grad():
            greedy = self.model.q_net(nxt).argmax(dim=1)
            p_next = torch.sigmoid(self.target(nxt)).gather(1, greedy[:, None]).squeeze(1)
            gamma = 1.0 if self.task == "episodic" else 1.0 - 1.0 / EPISODE_LIMIT
            # Episodic time limit (SB3 stores it as a timeout): the search failed there, no bootstrap.
            limit = torch.as_tensor(timeout.astype(np.float32)) if self.task == "episodic" else torch.zeros_like(found)
            target = found + (1 - found) * (1 - done_t) * (1 - limit) * gamma * p_next
        logits = self.net(obs).gather(1, act[:, None]).squeeze(1)
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, target.clamp(0, 1))
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        self.updates += 1
        if self.updates % LEARNED_TARGET_EVERY == 0:
            self.target.load_state_dict(self.net.state_dict())

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything recorded, as the arrays of `estimators.npz`."""
        # Visits still open when training stops have no outcome yet: they are left out.
        keys = sorted(set(self.q_ext) | set(self.visits))
        width = key_width(self.mode)
        k = np.array(keys, dtype=np.int16).reshape(-1, width)
        qext = np.array([self.q_ext.get(key, [np.nan, np.nan]) for key in keys], dtype=np.float32).reshape(-1, 2)
        vis = np.array([self.visits.get(key, np.zeros(N_ACTIONS)) for key in keys], dtype=np.int32).reshape(-1, N_ACTIONS)
        suc = np.array([self.succ.get(key, np.zeros(N_ACTIONS)) for key in keys], dtype=np.int32).reshape(-1, N_ACTIONS)
        out = {"keys": k, "q_extremes": qext, "visits": vis, "successes": suc,
               "global_q": np.array(self.global_q, dtype=np.float32),
               "base_rate": np.array(suc.sum() / max(vis.sum(), 1), dtype=np.float64),
               "task": np.array(self.task), "obs_mode": np.array(self.mode)}
        if self.net is not None:
            out |= self.net.numpy_layers()
        return out

    def save(self, folder: Path) -> Path:
        """Write `estimators.npz` into the model folder."""
        path = Path(folder) / ESTIMATORS_FILE
        np.savez_compressed(path, **self.arrays())
        return path


@dataclass(frozen=True)
class TrainingEstimates:
    """The recorded tables and the success network of one model, looked up per decision."""

    mode: str
    keys: dict[tuple, int]
    q_extremes: np.ndarray
    visits: np.ndarray
    successes: np.ndarray
    global_q: np.ndarray
    base_rate: float
    learned: list

    @classmethod
    def load(cls, folder: Path) -> TrainingEstimates | None:
        """The estimates stored beside a model, or None if it was trained without them."""
        path = Path(folder) / ESTIMATORS_FILE
        if not path.exists():
            return None
        z = np.load(path, allow_pickle=False)
        keys = {tuple(int(v) for v in row): i for i, row in enumerate(z["keys"])}
        learned = []
        i = 0
        while f"learned_w{i}" in z:
            if i:
                learned.append(None)
            learned.append((z[f"learned_w{i}"], z[f"learned_b{i}"]))
            i += 1
        return cls(str(z["obs_mode"]), keys, z["q_extremes"], z["visits"], z["successes"], z["global_q"],
                   float(z["base_rate"]), learned)

    def q_bounds(self, key: tuple) -> tuple[float, float, int]:
        """(Qmin, Qmax, seen) of a state over training; the extremes over all states where it was never seen."""
        i = self.keys.get(tuple(key))
        if i is None or not np.all(np.isfinite(self.q_extremes[i])):
            return float(self.global_q[0]), float(self.global_q[1]), 0
        return float(self.q_extremes[i, 0]), float(self.q_extremes[i, 1]), int(self.visits[i].sum())

    def memory(self, key: tuple) -> np.ndarray:
        """Share of training visits of (state, action) followed by a find; the training base rate where never visited."""
        i = self.keys.get(tuple(key))
        out = np.full(N_ACTIONS, self.base_rate)
        if i is not None:
            v = self.visits[i]
            out = np.where(v > 0, self.successes[i] / np.maximum(v, 1), self.base_rate)
        return out

    def learned_success(self, obs: np.ndarray) -> np.ndarray:
        """The success network's P(s, a) for a batch of observations."""
        logits = numpy_forward(self.learned, np.asarray(obs, dtype=np.float32).reshape(len(obs), -1))
        return 1.0 / (1.0 + np.exp(-logits.astype(np.float64)))
