"""Checks of the output-folder options the commands share (--out, --tensorboard)."""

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


def check_run_folder(path: Path, force: bool, results: tuple[str, ...], what: str) -> None:
    """--out of a command that writes `results` into a folder: a folder (or none yet), and one holding an earlier
    run only with --force, so a mistyped --out does not overwrite that run's logs."""
    check_folder(path, "--out", what)
    present = [name for name in results if (path / name).exists()]
    if present and not force:
        raise XdroneError(f"--out {path} already holds a run ({', '.join(present)}); "
                          "use --force to overwrite it or choose another folder")
