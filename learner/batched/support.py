"""What the batched DQN trainer can train: the Q-network shapes it stacks and the SB3 options it implements."""

from __future__ import annotations

import torch


def mlp_shapes(model) -> list[tuple[int, int]]:
    """(in, out) of each Linear of a DQN's Q-network; ValueError unless it is Linear/ReLU alternating."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(model.q_net.features_extractor, FlattenExtractor):
        raise ValueError("the batched trainer needs a flat observation (FlattenExtractor)")
    mods = list(model.q_net.q_net)
    shapes = []
    for i, m in enumerate(mods):
        want_linear = i % 2 == 0
        if want_linear and isinstance(m, torch.nn.Linear) and m.bias is not None:
            shapes.append((m.in_features, m.out_features))
        elif not want_linear and isinstance(m, torch.nn.ReLU):
            continue
        else:
            raise ValueError(f"the batched trainer needs a Linear/ReLU MLP Q-network, found {m!r}")
    if not mods or not isinstance(mods[-1], torch.nn.Linear):
        raise ValueError("the Q-network must end with a Linear layer")
    return shapes


def check_supported(model) -> None:
    """Refuse the DQN options this trainer does not implement, rather than silently differ."""
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.type_aliases import TrainFrequencyUnit

    problems = []
    if model.train_freq.unit != TrainFrequencyUnit.STEP:
        problems.append("train_freq in episodes")
    if getattr(model, "n_steps", 1) != 1:
        problems.append("n-step returns")
    if model.optimize_memory_usage:
        problems.append("optimize_memory_usage")
    if model.replay_buffer_class is not ReplayBuffer or not model.replay_buffer.handle_timeout_termination:
        problems.append("a replay buffer other than SB3's default")
    opt = model.policy.optimizer
    group = opt.param_groups[0]
    if type(opt) is not torch.optim.Adam or group.get("weight_decay", 0) != 0 or group.get("amsgrad") \
            or group.get("maximize") or len(opt.param_groups) != 1:
        problems.append("an optimiser other than plain Adam")
    if problems:
        raise ValueError("the batched trainer does not implement " + ", ".join(problems))
