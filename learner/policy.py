"""SB3's DQN MlpPolicy, unchanged in what it computes, minus one per-step overhead."""

from __future__ import annotations

from stable_baselines3.dqn.policies import DQNPolicy


class DQNMlpPolicy(DQNPolicy):
    """`MlpPolicy` that skips re-walking the module tree when the train/eval mode is unchanged.

    SB3 calls `set_training_mode(False)` before every single action and `(True)` before every
    gradient step; torch's `Module.train` visits every submodule each time, which costs about a
    quarter of a 35 000-step run on this tiny network. The network, the optimiser and the
    learning rule are SB3's own.
    """

    def set_training_mode(self, mode: bool) -> None:
        """Switch train/eval mode only when it changes."""
        if getattr(self, "_mode_cache", None) is mode:
            return
        super().set_training_mode(mode)
        self._mode_cache = mode
