"""The four moves, in the one index order of docs/interfaces.md, and what each does on the grid.

No pymavlink here: the flight simulator's grid world imports this module.
"""

from __future__ import annotations

ACTIONS: tuple[str, ...] = ("left", "right", "forward", "backward")
"""Action names by index: 0 = left (west), 1 = right (east), 2 = forward (north), 3 = backward (south)."""

N_ACTIONS = len(ACTIONS)

MOVES: tuple[tuple[int, int], ...] = ((0, -1), (0, 1), (1, 0), (-1, 0))
"""(d north, d east) in cells for each action index: left (west), right (east), forward (north), backward (south)."""


def action_columns(prefix: str) -> tuple[str, ...]:
    """Per-action names in action order: action_columns("q") = ("q_left", "q_right", "q_forward", "q_backward")."""
    return tuple(f"{prefix}_{name}" for name in ACTIONS)


Q_COLUMNS = action_columns("q")
"""CSV columns of the Q-values (probe logs, replay output)."""
P_COLUMNS = action_columns("p")
"""CSV columns of the success probabilities."""


def action_index(action: int | str) -> int:
    """Index of an action given by index or (case-insensitive) name; ValueError when unknown."""
    if isinstance(action, str):
        name = action.strip().lower()
        if name in ACTIONS:
            return ACTIONS.index(name)
        if name.isdigit():
            action = int(name)
        else:
            raise ValueError(f"unknown action {action!r}; expected one of {', '.join(ACTIONS)}")
    if isinstance(action, bool) or not isinstance(action, int) and not hasattr(action, "__index__"):
        raise ValueError(f"unknown action {action!r}; expected one of {', '.join(ACTIONS)}")
    index = int(action)
    if not 0 <= index < N_ACTIONS:
        raise ValueError(f"unknown action index {index}; expected 0..{N_ACTIONS - 1} ({', '.join(ACTIONS)})")
    return index


def action_name(action: int | str) -> str:
    """Name of an action given by index or name; ValueError when unknown."""
    return ACTIONS[action_index(action)]

COLOURS: dict[str, str] = {"left": "tab:blue", "right": "tab:orange", "forward": "tab:green", "backward": "tab:red"}
"""Each move's matplotlib colour, the same in every figure."""
