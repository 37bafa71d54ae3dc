"""Loading a trained agent with clear errors, and what task and observation mode it was trained for."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

from flightsim.world import WorldConfig
from learner.task.observation import observation_space
from protocol.actions import N_ACTIONS
from protocol.errors import XdroneError
from protocol.state import OBS_MODES
from protocol.tasks import check_task


@dataclass
class LoadedAgent:
    """A trained DQN and the task and observation mode it expects."""

    model: object
    task: str
    obs_mode: str
    path: Path


def _interrupted(exc: BaseException | None) -> bool:
    """True when `exc` is a Ctrl-C that a library wrapped: Python 3.11 reraises one that hits a class's
    `__set_name__` (torch's lazy imports inside DQN.load) as RuntimeError, which read as a damaged model."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def load_agent(path: str | Path, task: str | None = None) -> LoadedAgent:
    """Load a SB3 DQN zip; the task comes from its train.json (or `task`), the mode from its input size."""
    p = Path(path)
    if not p.exists():
        raise XdroneError(f"model file {p} does not exist")
    if p.is_dir():
        p = p / "model.zip"
        if not p.exists():
            raise XdroneError(f"{path} is a folder without model.zip")
    if not zipfile.is_zipfile(p):
        raise XdroneError(f"model file {p} is not a Stable-Baselines3 model (not a zip archive)")
    from stable_baselines3 import DQN

    try:
        model = DQN.load(p, device="cpu")
    except Exception as exc:  # SB3 raises many kinds for a damaged archive
        if _interrupted(exc):
            raise KeyboardInterrupt from None
        raise XdroneError(f"model file {p} could not be loaded: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None
    shape = getattr(model.observation_space, "shape", None)
    modes = {observation_space(mode, WorldConfig()).shape: mode for mode in OBS_MODES}
    if shape not in modes or getattr(model.action_space, "n", None) != N_ACTIONS:
        raise XdroneError(f"model {p} was not trained on a mailbox task (observation shape {shape})")
    meta_path = p.with_name("train.json")
    meta_task = None
    if meta_path.exists():
        try:
            meta_task = json.loads(meta_path.read_text()).get("task")
        except (json.JSONDecodeError, OSError):
            meta_task = None
    chosen = task or meta_task or "episodic"
    try:
        check_task(chosen)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    return LoadedAgent(model, chosen, modes[shape], p)
