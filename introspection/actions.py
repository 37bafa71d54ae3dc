"""The four moves, in the one index order of docs/interfaces.md."""

from __future__ import annotations

ACTIONS: tuple[str, ...] = ("left", "right", "forward", "backward")
"""Action names by index: 0 = left (west), 1 = right (east), 2 = forward (north), 3 = backward (south)."""

N_ACTIONS = len(ACTIONS)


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
