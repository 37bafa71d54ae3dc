"""DQN settings from text: `--lr`, `--dqn KEY=VALUE` and a sweep's `[[sweep.settings]]` tables.

Every key is checked here with a message naming it, so a typo never reaches Stable-Baselines3
as a confusing TypeError deep in a worker process. The values become `DQNSettings` (the
learning rate its own field, the rest in `extra`, which `DQNSettings.dqn_kwargs` hands to
`stable_baselines3.DQN`); `learning_starts` given here is absolute, not scaled with --steps.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable, Mapping

from learner.dqn.config import PAPER, DQNSettings


@dataclass(frozen=True)
class Option:
    """One settable DQN key: how to read it and what is allowed."""

    kind: str
    """int, float or int list (what the value is read as)."""
    check: Callable[[Any], bool]
    allowed: str
    """The allowed values in words, for the error message."""


def _unit(v: float) -> bool:
    return 0.0 <= v <= 1.0


OPTIONS: dict[str, Option] = {
    "learning_rate": Option("float", lambda v: v > 0, "a number > 0"),
    "exploration_fraction": Option("float", lambda v: 0.0 < v <= 1.0, "a number in (0, 1]"),
    "exploration_initial_eps": Option("float", _unit, "a number in [0, 1]"),
    "exploration_final_eps": Option("float", _unit, "a number in [0, 1]"),
    "gamma": Option("float", _unit, "a number in [0, 1]"),
    "tau": Option("float", lambda v: 0.0 < v <= 1.0, "a number in (0, 1]"),
    "max_grad_norm": Option("float", lambda v: v > 0, "a number > 0"),
    "target_update_interval": Option("int", lambda v: v >= 1, "a whole number >= 1"),
    "batch_size": Option("int", lambda v: v >= 1, "a whole number >= 1"),
    "buffer_size": Option("int", lambda v: v >= 1, "a whole number >= 1"),
    "train_freq": Option("int", lambda v: v >= 1, "a whole number >= 1"),
    "gradient_steps": Option("int", lambda v: v >= 1 or v == -1, "a whole number >= 1, or -1"),
    "learning_starts": Option("int", lambda v: v >= 0, "a whole number >= 0"),
    "net_arch": Option("int list", lambda v: len(v) >= 1 and all(n >= 1 for n in v),
                       "hidden layer sizes, e.g. 128,128"),
}
"""The DQN settings `--dqn` and a sweep may change (everything else stays SB3's / the paper's)."""


def _read(key: str, raw: Any, where: str) -> Any:
    """The value of `key` from a string (CLI) or a TOML value; ValueError naming key and value."""
    opt = OPTIONS[key]
    bad = ValueError(f"{where} {key}={raw}: expected {opt.allowed}")
    try:
        if opt.kind == "int list":
            items = raw if isinstance(raw, (list, tuple)) else str(raw).replace(",", " ").split()
            value: Any = [_int(v) for v in items]
        elif opt.kind == "int":
            value = _int(raw)
        else:
            if isinstance(raw, bool):
                raise ValueError
            value = float(raw)
            if value != value or value in (float("inf"), float("-inf")):
                raise ValueError
    except (TypeError, ValueError):
        raise bad from None
    if not opt.check(value):
        raise bad
    return value


def _int(raw: Any) -> int:
    if isinstance(raw, bool) or isinstance(raw, float):
        raise ValueError
    return int(str(raw).strip())


def parse_pairs(pairs: Iterable[str]) -> dict[str, Any]:
    """`KEY=VALUE` strings (repeatable `--dqn`) as checked values; ValueError naming a bad pair."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--dqn {pair!r}: expected KEY=VALUE, e.g. gamma=0.95")
        out.update(check_mapping({key: raw.strip()}, where="--dqn"))
    return out


def check_mapping(values: Mapping[str, Any], where: str = "DQN settings") -> dict[str, Any]:
    """Checked values of a mapping (a sweep's settings table); ValueError naming an unknown key."""
    out = {}
    for key, raw in values.items():
        if key not in OPTIONS:
            raise ValueError(f"{where}: unknown DQN setting {key!r}; known: {', '.join(sorted(OPTIONS))}")
        out[key] = _read(key, raw, where)
    return out


def settings_from(values: Mapping[str, Any], base: DQNSettings = PAPER, where: str = "DQN settings") -> DQNSettings:
    """`base` with checked `values` applied (learning_rate its field, the rest in `extra`)."""
    values = check_mapping(values, where)
    lr = values.pop("learning_rate", base.learning_rate)
    return replace(base, learning_rate=lr, extra={**base.extra, **values})


def option_args(settings: DQNSettings) -> list[str]:
    """The `--lr` / `--dqn` arguments that give `settings` (for the command recorded in train.json)."""
    args = [] if settings.learning_rate == PAPER.learning_rate else ["--lr", repr(settings.learning_rate)]
    for key, value in settings.extra.items():
        text = ",".join(map(str, value)) if isinstance(value, (list, tuple)) else repr(value)
        args += ["--dqn", f"{key}={text}"]
    return args


def parse_span(raw: object, name: str, top: float | None = None) -> tuple[float, float]:
    """A level (`0.5`) or a range drawn from per episode (`0:1.5`, or a TOML [low, high]) as (low, high);
    ValueError naming `name` and the value unless 0 <= low <= high (<= top)."""
    limit = "" if top is None else f" <= {top:g}"
    bad = ValueError(f"{name} {_span_text(raw)}: expected a number or a range LOW:HIGH with 0 <= LOW <= HIGH{limit}")
    try:
        if isinstance(raw, (list, tuple)):
            parts = list(raw)
        elif isinstance(raw, (int, float)) and not isinstance(raw, bool):
            parts = [raw]
        elif isinstance(raw, str):
            parts = raw.split(":")
        else:
            raise ValueError
        if not 1 <= len(parts) <= 2 or any(isinstance(v, bool) for v in parts):
            raise ValueError
        values = [float(v) for v in parts]
    except (TypeError, ValueError):
        raise bad from None
    low, high = values[0], values[-1]
    if not (0.0 <= low <= high < float("inf")) or (top is not None and high > top):
        raise bad
    return low, high


def _span_text(raw: object) -> str:
    return ":".join(map(str, raw)) if isinstance(raw, (list, tuple)) else str(raw)


def noise_from(range_noise: object = None, move_failure: object = None, where: str = "--"):
    """The training world's `flightsim.grid.Noise` from `--range-noise` and `--move-failure` (None when neither is
    given: the exact world); ValueError naming a bad one. `where` prefixes the keys (`--` for the command line)."""
    from flightsim.grid import Noise

    if range_noise is None and move_failure is None:
        return None
    sep = "-" if where == "--" else "_"  # a flag's spelling, or a TOML key's
    rn = (0.0, 0.0) if range_noise is None else parse_span(range_noise, f"{where}range{sep}noise")
    mf = (0.0, 0.0) if move_failure is None else parse_span(move_failure, f"{where}move{sep}failure", top=1.0)
    return Noise(rn, mf)


def noise_args(noise) -> list[str]:
    """The `--range-noise` / `--move-failure` arguments that give `noise` (for the recorded command)."""
    if noise is None:
        return []
    span = lambda lo, hi: f"{lo:g}" if lo == hi else f"{lo:g}:{hi:g}"  # noqa: E731
    return ["--range-noise", span(*noise.range_noise), "--move-failure", span(*noise.move_failure)]
