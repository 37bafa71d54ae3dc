"""The paper's DQN settings, written down in one place."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class DQNSettings:
    """Schroeter et al. (2022), sec. 5: SB3 DQN, 35 000 steps, lr 0.001, learning after 9 750 steps.

    Everything not listed takes Stable-Baselines3's default (buffer 1e6, batch 32, gamma 0.99,
    train_freq 4, target update every 10 000 steps, epsilon 1 -> 0.05 over 10 % of the run,
    a 64x64 MLP), as in the paper.
    """

    total_timesteps: int = 35_000
    learning_rate: float = 1e-3
    learning_starts: int = 9_750
    extra: dict[str, Any] = field(default_factory=dict)
    """Further keyword arguments for `stable_baselines3.DQN` (empty for the paper)."""

    def dqn_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for `stable_baselines3.DQN` (besides policy and env)."""
        extra = dict(self.extra)
        # `net_arch` is a policy argument; kept flat in `extra` so train.json reads like the command.
        if "net_arch" in extra:
            extra["policy_kwargs"] = {**extra.get("policy_kwargs", {}), "net_arch": list(extra.pop("net_arch"))}
        return {"learning_rate": self.learning_rate, "learning_starts": self.learning_starts, **extra}

    def as_dict(self) -> dict[str, Any]:
        """Plain dict for results files."""
        return asdict(self)


def learning_starts_for(settings: DQNSettings, steps: int | None) -> int:
    """Learning start of a run: the paper's proportion (9 750 of 35 000) when `steps` shortens or
    lengthens it, unless `learning_starts` was set explicitly in `extra` (then that, as given)."""
    if "learning_starts" in settings.extra:
        return int(settings.extra["learning_starts"])
    if steps is None:
        return settings.learning_starts
    return int(round(steps * settings.learning_starts / settings.total_timesteps))


PAPER = DQNSettings()
PROBE_INTERVAL = 250
"""Non-episodic task: steps between two Q-value probes (it has no episodes to probe after)."""
