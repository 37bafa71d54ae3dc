"""The agent's policy: SB3's DQN MlpPolicy minus two per-step overheads, and reading its Q-values."""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.dqn.policies import DQNPolicy


def q_values(model, observations: np.ndarray) -> np.ndarray:
    """Q-values of a SB3 DQN at a batch of observations, read through `model.q_net`."""
    with torch.no_grad():
        return model.q_net(torch.as_tensor(observations, device=model.device)).cpu().numpy()


class DQNMlpPolicy(DQNPolicy):
    """`MlpPolicy` with a lean path for the one-observation greedy action SB3 asks for every step.

    1. SB3 calls `set_training_mode(False)` before every single action and `(True)` before every
       gradient step; torch's `Module.train` walks the module tree each time. The mode is now
       switched only when it changes, by setting the flags of the Q-network's modules directly.
    2. Choosing the greedy action for one observation through torch (tensor conversion, checks,
       a dozen tiny ops, each with torch's dispatch cost) takes about 0.3 ms here, longer than the
       environment step. For a plain float Box observation and the Linear/ReLU Q-network, the same
       forward pass is done in numpy on views of the very same parameter tensors (the optimiser
       updates them in place, so the views always hold the current weights); anything else goes
       through SB3's own `predict`. The network, the optimiser and the learning rule are SB3's.
    """

    def set_training_mode(self, mode: bool) -> None:
        """Switch train/eval mode only when it changes, flag by flag as `Module.train` would."""
        if getattr(self, "_mode_cache", None) is mode:
            return
        modules = getattr(self, "_mode_modules", None)
        if modules is None:
            super().set_training_mode(mode)
            mods = tuple(self.q_net.modules())
            # A module with a train() of its own must keep being called: then torch walks the tree.
            if all(type(m).train is torch.nn.Module.train for m in mods):
                self._mode_modules = mods
        else:
            for m in modules:
                m.training = mode
        self.training = mode
        self._mode_cache = mode

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        """The greedy action(s), as SB3's `predict` returns them (DQN's policy is always greedy)."""
        layers = self._numpy_layers()
        if layers is None or not isinstance(observation, np.ndarray) or observation.dtype.kind != "f":
            return super().predict(observation, state, episode_start, deterministic)
        shape = self.observation_space.shape
        if observation.shape == shape:
            return np.asarray(numpy_forward(layers, observation.reshape(1, -1)).argmax(axis=1)[0]), state
        if observation.ndim == len(shape) + 1 and observation.shape[1:] == shape:
            return numpy_forward(layers, observation.reshape(len(observation), -1)).argmax(axis=1), state
        return super().predict(observation, state, episode_start, deterministic)

    def _numpy_layers(self) -> list[tuple[np.ndarray, np.ndarray] | None] | None:
        """(weight, bias) views per Linear, None per ReLU; None when the fast path does not apply."""
        cached = getattr(self, "_layers_cache", None)
        # Walking the module tree costs more than the forward pass: check the remembered tensors'
        # storage instead (a device or dtype move gives them new storage, load_state_dict does not).
        if cached is not None and cached[0] == tuple(p.data_ptr() for p in cached[1]):
            return cached[2]
        params = tuple(self.q_net.q_net.parameters())
        layers: list[tuple[np.ndarray, np.ndarray] | None] | None = []
        if not (isinstance(self.observation_space, spaces.Box)
                and isinstance(self.q_net.features_extractor, FlattenExtractor)
                and all(p.device.type == "cpu" and p.dtype == torch.float32 for p in params)):
            layers = None
        else:
            for m in self.q_net.q_net:
                if isinstance(m, torch.nn.Linear) and m.bias is not None:
                    layers.append((m.weight.detach().numpy().T, m.bias.detach().numpy()))
                elif isinstance(m, torch.nn.ReLU):
                    layers.append(None)
                else:
                    layers = None
                    break
        self._layers_cache = (tuple(p.data_ptr() for p in params), params, layers)
        return layers


def numpy_forward(layers: list[tuple[np.ndarray, np.ndarray] | None], x: np.ndarray) -> np.ndarray:
    """The Q-network's forward pass in float32 numpy."""
    x = x.astype(np.float32, copy=False)
    for layer in layers:
        if layer is None:
            x = np.maximum(x, 0.0)
        else:
            x = x @ layer[0] + layer[1]
    return x


def greedy_actions(layers: list[tuple[np.ndarray, np.ndarray] | None], first: np.ndarray | None,
                   observe) -> np.ndarray:
    """A rollout step's actions: `first` where given (>= 0), the greedy action of `observe()`'s batch elsewhere; when
    every first move is given, the network's pass (and the observation) is skipped: its choice would be thrown away."""
    if first is not None and np.all(first >= 0):
        return first
    acts = numpy_forward(layers, observe()).argmax(axis=1)
    return acts if first is None else np.where(first >= 0, first, acts)
