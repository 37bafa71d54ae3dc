"""A sweep file: a grid of tasks x observation modes x seeds x named DQN settings (TOML).

    [sweep]
    tasks = ["episodic", "non-episodic"]   # default both
    obs = ["paper", "history"]             # default ["paper"]; also "history2"
    seeds = [0, 1, 2]                      # default [0, 1, 2, 3, 4]
    steps = 35000                          # per agent; default the paper's 35 000
    eval_episodes = 200                    # default 200
    trainer = "batched"                    # or "sb3"; default batched

    [[sweep.settings]]                     # default one setting, "paper"
    name = "paper"

    [[sweep.settings]]
    name = "lr3e-4-128"
    learning_rate = 3e-4                   # any key of learner.dqn.options.OPTIONS
    net_arch = [128, 128]
    reward = "non-episodic-away"           # optional: a learner.task.rewards name (its task only)
    range_noise = "0:1.5"                  # optional: range-sensor noise, metres (1 sigma), a level or LOW:HIGH
    move_failure = "0:0.1"                 # optional: share of failed moves, a level or LOW:HIGH (batched only)

Every error names the field (and the setting) it is about.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from learner.dqn.config import DQNSettings
from flightsim.grid import Noise
from learner.dqn.options import noise_from, settings_from
from protocol.state import OBS_MODES
from protocol.tasks import TASKS

FIELDS = ("tasks", "obs", "seeds", "steps", "eval_episodes", "trainer", "settings")
WORLD_KEYS = ("range_noise", "move_failure")
"""A setting's keys for the training world (the rest are DQN settings)."""
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,39}$")


@dataclass(frozen=True)
class Setting:
    """One named variant of the DQN settings (and optionally the reward)."""

    name: str
    settings: DQNSettings
    reward: str | None = None
    noise: Noise | None = None
    """The training world's range noise and move failures (`xdrone train --range-noise/--move-failure`)."""


@dataclass(frozen=True)
class SweepConfig:
    """The grid of one sweep file."""

    tasks: tuple[str, ...] = TASKS
    obs: tuple[str, ...] = ("paper",)
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    steps: int | None = None
    eval_episodes: int = 200
    trainer: str = "batched"
    settings: tuple[Setting, ...] = field(default_factory=lambda: (Setting("paper", DQNSettings()),))


def _strings(where: str, value, allowed: tuple[str, ...]) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{where}: expected a non-empty list of names from {', '.join(allowed)}")
    for v in value:
        if v not in allowed:
            raise ValueError(f"{where}: unknown {v!r}; choose from {', '.join(allowed)}")
    return tuple(dict.fromkeys(value))


def _int(where: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{where}: expected a whole number >= {low}, got {value!r}")
    return value


def parse_sweep(doc: dict, source: str = "sweep") -> SweepConfig:
    """The sweep of a parsed TOML document; ValueError naming the bad field."""
    from learner.task.rewards import REWARDS

    if set(doc) != {"sweep"} or not isinstance(doc["sweep"], dict):
        extra = sorted(set(doc) - {"sweep"})
        raise ValueError(f"{source}: expected one [sweep] table" + (f", found {', '.join(extra)}" if extra else ""))
    s = doc["sweep"]
    unknown = sorted(set(s) - set(FIELDS))
    if unknown:
        raise ValueError(f"{source}: [sweep] unknown field {unknown[0]!r}; known: {', '.join(FIELDS)}")
    cfg = SweepConfig()
    tasks = _strings(f"{source}: [sweep] tasks", s["tasks"], TASKS) if "tasks" in s else cfg.tasks
    obs = _strings(f"{source}: [sweep] obs", s["obs"], OBS_MODES) if "obs" in s else cfg.obs
    seeds = cfg.seeds
    if "seeds" in s:
        if not isinstance(s["seeds"], list) or not s["seeds"]:
            raise ValueError(f"{source}: [sweep] seeds: expected a non-empty list of whole numbers")
        seeds = tuple(dict.fromkeys(_int(f"{source}: [sweep] seeds", v, 0) for v in s["seeds"]))
    steps = _int(f"{source}: [sweep] steps", s["steps"], 100) if "steps" in s else None
    episodes = _int(f"{source}: [sweep] eval_episodes", s["eval_episodes"], 1) if "eval_episodes" in s else 200
    trainer = s.get("trainer", "batched")
    if trainer not in ("batched", "sb3"):
        raise ValueError(f"{source}: [sweep] trainer: expected 'batched' or 'sb3', got {trainer!r}")
    settings = cfg.settings
    if "settings" in s:
        if not isinstance(s["settings"], list) or not s["settings"] or not all(isinstance(t, dict) for t in s["settings"]):
            raise ValueError(f"{source}: [[sweep.settings]]: expected one or more tables")
        settings = []
        for i, table in enumerate(s["settings"]):
            name = table.get("name")
            if not isinstance(name, str) or not NAME.match(name):
                raise ValueError(f"{source}: [[sweep.settings]] #{i + 1}: name: expected letters, digits, . _ - "
                                 f"(at most 40), got {name!r}")
            where = f"{source}: [[sweep.settings]] {name!r}"
            if any(x.name == name for x in settings):
                raise ValueError(f"{where}: the name is used twice")
            values = {k: v for k, v in table.items() if k not in ("name", "reward", *WORLD_KEYS)}
            noise = noise_from(table.get("range_noise"), table.get("move_failure"), where=f"{where}: ")
            if noise is not None and trainer != "batched":
                raise ValueError(f"{where}: range_noise and move_failure need trainer = \"batched\"")
            reward = table.get("reward")
            if reward is not None:
                if reward not in REWARDS:
                    raise ValueError(f"{where}: reward: unknown {reward!r}; choose from {', '.join(REWARDS)}")
                other = [t for t in tasks if REWARDS[reward].task != t]
                if other:
                    raise ValueError(f"{where}: reward {reward!r} is for the {REWARDS[reward].task} task; "
                                     f"the sweep also has {', '.join(other)} (give tasks = [\"{REWARDS[reward].task}\"])")
            settings.append(Setting(name, settings_from(values, where=where), reward, noise))
        settings = tuple(settings)
    return SweepConfig(tasks, obs, seeds, steps, episodes, trainer, settings)


def load_sweep(path: Path) -> SweepConfig:
    """Read and check a sweep file; ValueError naming the file and the bad field."""
    try:
        doc = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"sweep file {path} does not exist") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"sweep file {path} is not valid TOML: {exc}") from None
    return parse_sweep(doc, str(path))


def sweep_jobs(cfg: SweepConfig, out: Path, tensorboard: Path | None = None) -> list:
    """The grid's jobs: out/<setting>/<obs>/<task>/seed<N>, runs <task>-<obs>-seed<N>-<setting>."""
    from learner.dqn.jobs import Job
    from learner.dqn.tensorboard_log import run_name

    jobs = []
    for st in cfg.settings:
        for mode in cfg.obs:
            for task in cfg.tasks:
                for seed in cfg.seeds:
                    job = Job(task, mode, seed, out / st.name / mode / task / f"seed{seed}", cfg.steps, st.settings,
                              st.reward, noise=st.noise)
                    if tensorboard is not None:
                        job = replace(job, tensorboard=tensorboard / run_name(task, mode, seed, st.name))
                    jobs.append(job)
    return jobs
