"""The discrete state of one step: the observation modes and the key of the per-state normalisation.

The grid and flight environments build it, the decision message carries it, and the ground
station keys its Q-value histories on it, so all of them share this one definition.
"""

from __future__ import annotations

from dataclasses import dataclass

OBS_MODES: tuple[str, ...] = ("paper", "history", "history2", "belief")
"""Observation modes by index (DEBUG_FLOAT_ARRAY data[11]: 0 = paper, 1 = history, 2 = history2, 3 = belief)."""

HISTORY_STEPS: dict[str, int] = {"paper": 0, "history": 1, "history2": 2, "belief": 1}
"""Steps of (range change, previous action) each mode remembers."""

BELIEF_FIELDS: tuple[str, ...] = ("left", "right", "forward", "backward", "candidates", "expected_moves")
"""belief: what the mode adds to `history` (`learner.task.belief`): the share in percent of the mailbox cells still
possible after every reading since the start (or the last find) that lie to the left (west), right, forward
(north) and backward of the drone, how many cells are still possible, and their mean Manhattan distance in moves."""

CHANGE_STEPS = 10
"""Range changes are counted in 0.1 m steps (decimetres): -10..10 for a 1 m move."""


def check_mode(mode: str) -> str:
    """Return `mode` if it is a known observation mode, else raise ValueError naming the choices."""
    if mode not in OBS_MODES:
        raise ValueError(f"unknown observation mode {mode!r}; choose one of {', '.join(OBS_MODES)}")
    return mode


def history_steps(mode: str) -> int:
    """How many steps of (range change, previous action) a mode's observation holds: 0, 1 or 2."""
    return HISTORY_STEPS[check_mode(mode)]


@dataclass(frozen=True)
class Discrete:
    """The discrete state of one step (what the tracker keys on)."""

    x: int
    y: int
    d: int
    delta: int = 0
    """Last range change in decimetres (-CHANGE_STEPS..CHANGE_STEPS); 0 in paper mode."""
    prev_action: int = -1
    delta_before: int = 0
    """history2: the range change of the step before (decimetres); 0 before the second move and in other modes."""
    prev_action_before: int = -1
    """history2: the action of the step before; -1 before the second move and in other modes."""
    belief: tuple[int, ...] = ()
    """belief: the BELIEF_FIELDS values (integers); empty in other modes."""

    def key(self, mode: str) -> tuple[int, ...]:
        """The hashable state used for the per-state normalisation: (x, y, d), plus (delta, prev) per remembered step,
        plus the belief's values in the belief mode."""
        return (self.x, self.y, self.d) + tuple(v for pair in self.memory(mode) for v in pair) + self.belief_in(mode)

    @classmethod
    def from_key(cls, key, mode: str) -> Discrete:
        """The state a `key(mode)` tuple stands for (what the mode does not observe at its default)."""
        values = [int(v) for v in key]
        steps = history_steps(mode)
        memory = values[3:3 + 2 * steps] + [0, -1] * (2 - steps)
        return cls(*values[:3], *memory, tuple(values[3 + 2 * steps:]))

    def belief_in(self, mode: str) -> tuple[int, ...]:
        """The belief values `mode` observes: all of BELIEF_FIELDS in the belief mode, none otherwise."""
        return tuple(self.belief) if mode == "belief" else ()

    def memory(self, mode: str) -> tuple[tuple[int, int], ...]:
        """The (range change, previous action) pairs `mode` observes, the latest first."""
        return ((self.delta, self.prev_action), (self.delta_before, self.prev_action_before))[:history_steps(mode)]

    def seen_in(self, mode: str) -> Discrete:
        """This state as `mode` observes it: what the mode does not remember at its default (0, -1, no belief)."""
        pairs = [v for pair in self.memory(mode) for v in pair]
        pairs += [0, -1] * (2 - len(pairs) // 2)
        return Discrete(self.x, self.y, self.d, *pairs, self.belief_in(mode))

    def after(self, mode: str, x: int, y: int, d: int, delta: int, action: int, belief: tuple[int, ...] = ()) -> Discrete:
        """The state after a move: the new cell, range bin, change and action, what `mode` remembers of this one, and
        the belief after it (the filter's, `learner.task.belief`; ignored outside the belief mode)."""
        return Discrete(x, y, d, delta, action, self.delta, self.prev_action, tuple(belief)).seen_in(mode)


def key_width(mode: str) -> int:
    """Length of a mode's state key: 3 + 2 per remembered step, + the belief's values in the belief mode."""
    return 3 + 2 * history_steps(mode) + (len(BELIEF_FIELDS) if mode == "belief" else 0)
