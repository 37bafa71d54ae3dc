"""The discrete state of one step: the observation modes and the key of the per-state normalisation.

The grid and flight environments build it, the decision message carries it, and the ground
station keys its Q-value histories on it, so all of them share this one definition.
"""

from __future__ import annotations

from dataclasses import dataclass

OBS_MODES: tuple[str, ...] = ("paper", "history")
"""Observation modes by index (DEBUG_FLOAT_ARRAY data[11]: 0 = paper, 1 = history)."""

CHANGE_STEPS = 10
"""Range changes are counted in 0.1 m steps (decimetres): -10..10 for a 1 m move."""


def check_mode(mode: str) -> str:
    """Return `mode` if it is a known observation mode, else raise ValueError naming the choices."""
    if mode not in OBS_MODES:
        raise ValueError(f"unknown observation mode {mode!r}; choose one of {', '.join(OBS_MODES)}")
    return mode


@dataclass(frozen=True)
class Discrete:
    """The discrete state of one step (what the tracker keys on)."""

    x: int
    y: int
    d: int
    delta: int = 0
    """Last range change in decimetres (-CHANGE_STEPS..CHANGE_STEPS); 0 in paper mode."""
    prev_action: int = -1

    def key(self, mode: str) -> tuple[int, ...]:
        """The hashable state used for the per-state normalisation: (x, y, d), plus (delta, prev) in history mode."""
        return (self.x, self.y, self.d) if mode == "paper" else (self.x, self.y, self.d, self.delta, self.prev_action)
