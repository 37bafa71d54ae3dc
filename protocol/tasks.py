"""The two tasks of the mailbox search, in the index order the decision message uses."""

from __future__ import annotations

TASKS: tuple[str, ...] = ("episodic", "non-episodic")
"""Task names by index (DEBUG_FLOAT_ARRAY data[1]: 0 = episodic, 1 = non-episodic)."""


def check_task(task: str) -> str:
    """Return `task` if known, else raise ValueError naming the choices."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
    return task
