"""Training curves for TensorBoard: SB3's own scalars and ours, one run per agent.

`--tensorboard DIR` (xdrone train, reproduce, sweep) gives every agent the run `DIR/<name>`,
named `task-obs-seed<N>[-setting]` (`run_name`), so `tensorboard --logdir DIR` lays seeds and
settings side by side. The scalars:
- SB3's, under SB3's tags: `rollout/ep_rew_mean` and `rollout/ep_len_mean` (the last 100
  episodes), `rollout/exploration_rate`, `train/loss` (the Huber loss of the last update),
  `train/learning_rate`. With `--trainer sb3` SB3's own logger writes them (at its rule: every
  4th episode; we add a write every `DUMP_EVERY` steps, which the non-episodic task, having no
  episodes, would otherwise never get); the batched trainer writes the same tags at the same rule
  itself (`BatchedBoard`).
- ours: `rollout/finds_per_1000` (finds in training per 1000 steps, since the last write),
  `probe/<probe>/P_<action>` (the success probability per action at each probe, as in the
  figures), `eval/success_rate`, `eval/mean_ratio` and, non-episodic, `eval/finds_per_1000`
  (learner.experiments.finds.finds_per_1000, mean over its 20 mailbox seeds) at the last step.
Nothing here draws from a random stream: an agent trains the same with or without it.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np

DUMP_EVERY = 1000
"""Steps between two writes when no episode ends (the non-episodic task)."""
LOG_INTERVAL = 4
"""SB3's DQN default: a write after every 4th episode."""
WINDOW = 100
"""SB3's stats window: episode means over the last 100 episodes."""


def run_name(task: str, obs_mode: str, seed: int, setting: str | None = None) -> str:
    """The TensorBoard run of one agent: task-obs-seed<N>[-setting]."""
    return f"{task}-{obs_mode}-seed{seed}" + (f"-{setting}" if setting else "")


def writer(folder: Path):
    """A SummaryWriter for one run folder (torch's; it needs the `tensorboard` package)."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as exc:  # torch is there; its writer needs the tensorboard package
        raise RuntimeError("--tensorboard needs the tensorboard package: pip install tensorboard") from exc
    folder.mkdir(parents=True, exist_ok=True)
    return SummaryWriter(log_dir=str(folder))


def check_available() -> None:
    """ValueError with the install line when the tensorboard package is missing."""
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        raise ValueError("--tensorboard needs the tensorboard package: pip install tensorboard") from None


class BatchedBoard:
    """SB3's scalars for the agents of one batched run, at SB3's rule; agents without a folder write nothing."""

    def __init__(self, folders: list[Path | None], episodic: list[bool]) -> None:
        self.writers = [writer(f) if f is not None else None for f in folders]
        self.episodic = episodic
        n = len(folders)
        self.returns = [deque(maxlen=WINDOW) for _ in range(n)]
        self.lengths = [deque(maxlen=WINDOW) for _ in range(n)]
        self.ep_return = np.zeros(n)
        self.ep_len = np.zeros(n, dtype=np.int64)
        self.episodes = np.zeros(n, dtype=np.int64)
        self.finds = np.zeros(n, dtype=np.int64)
        self.since = np.zeros(n, dtype=np.int64)

    @property
    def active(self) -> bool:
        """True when some agent writes a run."""
        return any(w is not None for w in self.writers)

    def step(self, t: int, rewards: np.ndarray, ended: np.ndarray, found: np.ndarray, exploration: float,
             loss: np.ndarray | None, lr: float) -> None:
        """After env step t of every agent: the episode bookkeeping of SB3's Monitor, and the writes due."""
        self.ep_return += rewards
        self.ep_len += 1
        self.finds += found
        self.since += 1
        for k, w in enumerate(self.writers):
            if w is None:
                continue
            due = False
            if ended[k]:
                # Monitor rounds the episode return to 6 digits.
                self.returns[k].append(round(float(self.ep_return[k]), 6))
                self.lengths[k].append(int(self.ep_len[k]))
                self.episodes[k] += 1
                due = self.episodic[k] and self.episodes[k] % LOG_INTERVAL == 0
            if not self.episodic[k] and t % DUMP_EVERY == 0:
                due = True
            if due:
                self._write(k, t, exploration, None if loss is None else float(loss[k]), lr)
        self.ep_return[ended] = 0.0
        self.ep_len[ended] = 0

    def _write(self, k: int, t: int, exploration: float, loss: float | None, lr: float) -> None:
        w = self.writers[k]
        if self.returns[k]:
            w.add_scalar("rollout/ep_rew_mean", float(np.mean(self.returns[k])), t)
            w.add_scalar("rollout/ep_len_mean", float(np.mean(self.lengths[k])), t)
        w.add_scalar("rollout/exploration_rate", exploration, t)
        w.add_scalar("rollout/finds_per_1000", 1000.0 * self.finds[k] / max(self.since[k], 1), t)
        if loss is not None:
            w.add_scalar("train/loss", loss, t)
            w.add_scalar("train/learning_rate", lr, t)
        self.finds[k] = self.since[k] = 0

    def close(self) -> None:
        """Flush and close every writer."""
        for w in self.writers:
            if w is not None:
                w.close()


def huber_per_agent(diff: np.ndarray) -> np.ndarray:
    """smooth_l1_loss (beta 1, mean over the batch) per agent of (A, batch) differences."""
    a = np.abs(diff)
    return np.where(a < 1.0, 0.5 * diff * diff, a - 0.5).mean(axis=1)


def sb3_logger(folder: Path):
    """SB3's logger writing TensorBoard events into `folder` (exactly that folder: no `_1` suffix)."""
    from stable_baselines3.common.logger import configure

    check_available()
    folder.mkdir(parents=True, exist_ok=True)
    return configure(str(folder), ["tensorboard"])


def sb3_callback(episodic: bool):
    """SB3 callback: our finds rate, and a write every DUMP_EVERY steps where episodes do not end."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Board(BaseCallback):
        finds = since = 0

        def _on_step(self) -> bool:
            self.finds += int(self.locals["infos"][0].get("found", False))
            self.since += 1
            dump = not episodic and self.num_timesteps % DUMP_EVERY == 0
            if episodic and self.locals["dones"][0]:
                # SB3 dumps after this callback, on the same step, when its episode count is due.
                dump = (self.model._episode_num + 1) % LOG_INTERVAL == 0
            if dump:
                self.logger.record("rollout/finds_per_1000", 1000.0 * self.finds / max(self.since, 1))
                self.finds = self.since = 0
                if not episodic:
                    self.model.dump_logs()
            return True

    return _Board()


def write_results(folder: Path, step: int, probs: dict, ev: dict, finds: dict | None) -> None:
    """Our post-training scalars into the agent's run: probe probabilities over training, evaluation, finds."""
    from protocol.actions import ACTIONS

    w = writer(folder)
    try:
        for probe, series in probs.items():
            for t, p in series:
                for a, v in zip(ACTIONS, p):
                    w.add_scalar(f"probe/{probe}/P_{a}", float(v), int(t))
        w.add_scalar("eval/success_rate", float(ev["success_rate"]), step)
        if ev.get("mean_ratio") is not None:
            w.add_scalar("eval/mean_ratio", float(ev["mean_ratio"]), step)
        if finds is not None:
            w.add_scalar("eval/finds_per_1000", float(finds["mean"]), step)
    finally:
        w.close()


def read_scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar of a run folder as tag -> [(step, value)] (tensorboard's own event reader)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(folder), size_guidance={"scalars": 0})
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}
