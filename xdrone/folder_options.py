"""Checks of the output-folder options the training commands share (--out, --tensorboard)."""

from __future__ import annotations

from pathlib import Path

from protocol.errors import XdroneError


def check_folder(path: Path, option: str, what: str) -> None:
    """Refuse a file where a folder is expected, at `path` or above it: one line naming `option`."""
    for f in (path, *path.parents):
        if f.exists() and not f.is_dir():
            raise XdroneError(f"{option} {path}: {f} is a file; give a folder for {what}")


def check_tensorboard(folder: Path) -> None:
    """--tensorboard: a folder (or none yet) and the writer installed."""
    from learner.dqn.tensorboard_log import check_available

    check_folder(folder, "--tensorboard", "the runs")
    try:
        check_available()
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
