"""The TOML scenario format of `xdrone mission`, with validation that names the bad field.

A scenario is a handful of tables; every key has a default except `mission.model`:

    [mission]  name, task ("episodic" | "non-episodic"), seed, model (path, relative to the file),
               speedup ("max" or a number), timeout_s (wall clock for the whole run)
    [home]     lat, lon, alt (the square's south-west corner; alt = ground MSL)
    [vehicle]  params (a parameter file in MAVProxy's `param save` format, relative to the file)
    [station]  sysid (default 1: the explanations come from a component of the vehicle's own
               system, so MAVSDK and QGroundControl show them with the vehicle's messages; 252
               makes the station a separate ground system)
    [world]    size (m), mailboxes ("random" or a list of [north, east] in metres), mailbox_seed
    [flight]   altitude, start ([x, y] cell or "random"), tolerance, settle, move_timeout
    [wind]     speed, direction, gust
    [sensors]  gps_noise, baro_noise, range_noise, seed (None: the vehicle's defaults, except range_noise,
               DEFAULT_RANGE_NOISE_M = 0.3 m: a realistic ranging sensor; 0 flies an exact one)
    [run]      episodes, steps, finds, step_budget (the search ends after this many steps, and success is
               judged within it: the estimates' horizon; 0 = none), estimates (default true: each decision
               carries the success estimates; false: the paper's figures only, for judging the agent alone)
    [expect]   found_within_steps, min_finds, never_outside_fence, min_explanations
    [faults]   loss, duplicate, reorder, corrupt (percent per datagram and direction), latency, jitter
               (a number of milliseconds, or "100ms" / "0.1s"), seed (default mission.seed): a relay
               with these faults on every link (pilot, station and monitor to the vehicle);
               gps_dropout = [after_s, duration_s]: simulated seconds after take-off, GPS off
               (the vehicle's SIM_GPS_DISABLE parameter, set by the monitor)
    [signing]  passphrase: MAVLink 2 signing on every process and link (`--signing PASSPHRASE`)

Without a [faults] or [signing] table the mission runs as before: no relay, no signing.
"""

from __future__ import annotations

import math
import secrets
import tomllib
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from protocol.errors import XdroneError
from protocol.tasks import TASKS


class ScenarioError(XdroneError):
    """A mission file that cannot be run; the message names the file and the field."""


@dataclass
class MissionTable:
    """[mission]"""

    name: str = "mission"
    task: str = "episodic"
    seed: int = 0
    model: str = ""
    speedup: str | float = "max"
    timeout_s: float = 300.0


@dataclass
class HomeTable:
    """[home]"""

    lat: float = 47.397742
    lon: float = 8.545594
    alt: float = 488.0


@dataclass
class VehicleTable:
    """[vehicle]"""

    params: str = ""


@dataclass
class StationTable:
    """[station]"""

    sysid: int = 1


@dataclass
class WorldTable:
    """[world]"""

    size: float = 40.0
    mailboxes: str | list = "random"
    mailbox_seed: int | str = 0
    """The seed of the random mailboxes, or "random": a fresh one for every run, printed and reported."""


@dataclass
class FlightTable:
    """[flight]"""

    altitude: float = 5.0
    start: str | list = "random"
    tolerance: float = 0.1
    settle: float = 0.3
    move_timeout: float = 15.0


@dataclass
class WindTable:
    """[wind]"""

    speed: float = 0.0
    direction: float = 0.0
    gust: float = 0.0


DEFAULT_RANGE_NOISE_M = 0.3
"""The range sensor's noise (1 sigma, m) of a mission that does not set it, not the vehicle's exact 0 (SITL's): the
range to a mailbox is a radio ranging such as UWB, whose errors are about 0.1-0.3 m; a mission takes the upper end."""


@dataclass
class SensorsTable:
    """[sensors]; None keeps the vehicle's defaults (range_noise: DEFAULT_RANGE_NOISE_M; 0 is an exact sensor)."""

    gps_noise: float | None = None
    baro_noise: float | None = None
    range_noise: float | None = DEFAULT_RANGE_NOISE_M
    seed: int | None = None


@dataclass
class RunTable:
    """[run]: episodic episodes, or a step / find budget."""

    episodes: int = 1
    steps: int | None = None
    finds: int | None = None
    step_budget: int = 0
    """Steps the search may take in all (0: no budget); the estimates judge success within what is left of it."""
    estimates: bool = True
    """Each decision carries the success estimates (`xdrone fly` without `--no-estimates`); they never steer the
    agent, so a flight without them flies the same moves, faster."""


@dataclass
class ExpectTable:
    """[expect]: checked after the run; a failed one makes the exit code 1."""

    found_within_steps: int | None = None
    min_finds: int | None = None
    never_outside_fence: bool = False
    min_explanations: int | None = None


@dataclass
class FaultsTable:
    """[faults]: link faults on every link of the mission, and an injected GPS dropout."""

    loss: float = 0.0
    latency: str | float = 0.0
    jitter: str | float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    seed: int | None = None
    gps_dropout: list | None = None


@dataclass
class SigningTable:
    """[signing]: MAVLink 2 signing with the key SHA-256(passphrase), as MAVProxy's `signing setup`."""

    passphrase: str = ""


LINK_NAMES = ("pilot", "station", "monitor")
"""The mission's links to the vehicle, in the order their relays' seeds are numbered."""


@dataclass
class Scenario:
    """A whole mission file."""

    mission: MissionTable = field(default_factory=MissionTable)
    home: HomeTable = field(default_factory=HomeTable)
    vehicle: VehicleTable = field(default_factory=VehicleTable)
    station: StationTable = field(default_factory=StationTable)
    world: WorldTable = field(default_factory=WorldTable)
    flight: FlightTable = field(default_factory=FlightTable)
    wind: WindTable = field(default_factory=WindTable)
    sensors: SensorsTable = field(default_factory=SensorsTable)
    run: RunTable = field(default_factory=RunTable)
    expect: ExpectTable = field(default_factory=ExpectTable)
    faults: FaultsTable | None = None
    signing: SigningTable | None = None
    path: Path = Path("mission.toml")
    drawn: list[str] = field(default_factory=list)
    """Values drawn at random when the file was loaded ("world.mailbox_seed = 815"), to print and report."""

    @property
    def model_path(self) -> Path:
        """The model file, relative paths taken from the mission file's folder."""
        p = Path(self.mission.model)
        return p if p.is_absolute() else (self.path.parent / p)

    @property
    def params_path(self) -> Path | None:
        """The vehicle's parameter file, or None."""
        if not self.vehicle.params:
            return None
        p = Path(self.vehicle.params)
        return p if p.is_absolute() else (self.path.parent / p)

    @property
    def speedup_arg(self) -> str:
        """The vehicle's --speedup argument."""
        return str(self.mission.speedup)

    def mailbox_list(self) -> list[tuple[float, float]]:
        """Fixed mailbox positions, or [] for random ones."""
        return [] if self.world.mailboxes == "random" else [(float(n), float(e)) for n, e in self.world.mailboxes]

    def link_faults(self, link: str):
        """The FaultConfig of one mission link, or None without a [faults] table.

        Each link has its own fault pattern: seed * 10 + the link's index in LINK_NAMES.
        """
        from linkfaults.model import FaultConfig, parse_duration

        f = self.faults
        if f is None:
            return None
        seed = self.mission.seed if f.seed is None else f.seed
        return FaultConfig(loss=f.loss / 100, latency_s=parse_duration(f.latency, "faults.latency"),
                           jitter_s=parse_duration(f.jitter, "faults.jitter"), duplicate=f.duplicate / 100,
                           reorder=f.reorder / 100, corrupt=f.corrupt / 100, seed=seed * 10 + LINK_NAMES.index(link))

    @property
    def gps_dropout(self) -> tuple[float, float] | None:
        """(after_s, duration_s) in simulated seconds after take-off, or None."""
        if self.faults is None or self.faults.gps_dropout is None:
            return None
        after, duration = self.faults.gps_dropout
        return float(after), float(duration)

    @property
    def passphrase(self) -> str | None:
        """The signing passphrase, or None without a [signing] table."""
        return None if self.signing is None else self.signing.passphrase

    def start_cell(self) -> tuple[int, int] | None:
        """The fixed start cell, or None for a random one."""
        return None if self.flight.start == "random" else (int(self.flight.start[0]), int(self.flight.start[1]))


def _type_ok(value: Any, annotation: Any) -> bool:
    kinds = typing.get_args(annotation) or (annotation,)
    for kind in kinds:
        if kind is type(None) and value is None:
            return True
        if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            return True
        if kind is int and isinstance(value, int) and not isinstance(value, bool):
            return True
        if kind in (str, bool, list) and isinstance(value, kind):
            return True
    return False


def _type_name(annotation: Any) -> str:
    names = {int: "an integer", float: "a number", str: "a string", bool: "true or false", list: "a list"}
    kinds = [k for k in (typing.get_args(annotation) or (annotation,)) if k is not type(None)]
    return " or ".join(names.get(k, str(k)) for k in kinds)


def _build(table_cls, data: Any, where: str, file: Path):
    if not isinstance(data, dict):
        raise ScenarioError(f"{file}: [{where}] must be a table")
    known = {f.name: f for f in fields(table_cls)}
    hints = typing.get_type_hints(table_cls)
    for key, value in data.items():
        if key not in known:
            raise ScenarioError(f"{file}: unknown key '{where}.{key}' (known: {', '.join(known)})")
        if not _type_ok(value, hints[key]):
            raise ScenarioError(f"{file}: {where}.{key} must be {_type_name(hints[key])}, got {value!r}")
    return table_cls(**data)


def _fail(file: Path, name: str, why: str) -> None:
    raise ScenarioError(f"{file}: {name} {why}")


def check_model(s: Scenario) -> None:
    """Load the model as the pilot will, so a bad one is refused before any process starts."""
    from learner.dqn.model_io import load_agent

    try:
        load_agent(s.model_path, s.mission.task)
    except XdroneError as exc:
        raise ScenarioError(f"{s.path}: mission.model: {exc}") from None


def validate(s: Scenario) -> Scenario:
    """Check values (not only types); the message names the field and the file."""
    f = s.path
    m = s.mission
    if m.task not in TASKS:
        _fail(f, "mission.task", f"must be {' or '.join(map(repr, TASKS))}, got {m.task!r}")
    if not m.model:
        _fail(f, "mission.model", "is missing: name the trained model to fly")
    if not s.model_path.exists():
        _fail(f, "mission.model", f"file {s.model_path} does not exist")
    check_model(s)
    if isinstance(m.speedup, str) and m.speedup != "max":
        _fail(f, "mission.speedup", f"must be 'max' or a positive number, got {m.speedup!r}")
    if not isinstance(m.speedup, str) and not (m.speedup > 0 and math.isfinite(m.speedup)):
        _fail(f, "mission.speedup", f"must be 'max' or a positive number, got {m.speedup!r}")
    if s.params_path is not None and not s.params_path.is_file():
        _fail(f, "vehicle.params", f"file {s.params_path} does not exist")
    if not 1 <= s.station.sysid <= 255:
        _fail(f, "station.sysid", f"must be in 1..255, got {s.station.sysid}")
    if not 0 < m.timeout_s <= 86_400:
        _fail(f, "mission.timeout_s", f"must be in (0, 86400] seconds, got {m.timeout_s}")
    if not (-90 <= s.home.lat <= 90):
        _fail(f, "home.lat", f"must be a latitude in [-90, 90], got {s.home.lat}")
    if not (-180 <= s.home.lon <= 180):
        _fail(f, "home.lon", f"must be a longitude in [-180, 180], got {s.home.lon}")
    w = s.world
    if not 4 <= w.size <= 1000:
        _fail(f, "world.size", f"must be between 4 and 1000 m, got {w.size}")
    if isinstance(w.mailbox_seed, str):
        if w.mailbox_seed != "random":
            _fail(f, "world.mailbox_seed", f"must be a whole number >= 0 or 'random', got {w.mailbox_seed!r}")
        # Typical, not chosen: a demo flies whatever layout this draws, and says which.
        w.mailbox_seed = secrets.randbelow(1_000_000)
        s.drawn.append(f"world.mailbox_seed = {w.mailbox_seed}")
    elif w.mailbox_seed < 0:
        _fail(f, "world.mailbox_seed", f"must be a whole number >= 0 or 'random', got {w.mailbox_seed}")
    if isinstance(w.mailboxes, str):
        if w.mailboxes != "random":
            _fail(f, "world.mailboxes", f"must be 'random' or a list of [north, east], got {w.mailboxes!r}")
    else:
        for i, mb in enumerate(w.mailboxes):
            if not (isinstance(mb, list) and len(mb) == 2 and all(_type_ok(v, float) for v in mb)):
                _fail(f, f"world.mailboxes[{i}]", f"must be [north, east] in metres, got {mb!r}")
            if not (0 <= mb[0] <= w.size and 0 <= mb[1] <= w.size):
                _fail(f, f"world.mailboxes[{i}]", f"= {mb} lies outside the {w.size:g} m square")
        if not w.mailboxes:
            _fail(f, "world.mailboxes", "is an empty list; use 'random' for random mailboxes")
    fl = s.flight
    if not 0.5 <= fl.altitude <= 100:
        _fail(f, "flight.altitude", f"must be between 0.5 and 100 m, got {fl.altitude}")
    if isinstance(fl.start, str):
        if fl.start != "random":
            _fail(f, "flight.start", f"must be 'random' or an [x, y] cell, got {fl.start!r}")
    else:
        cells = int(round(w.size))
        if not (len(fl.start) == 2 and all(isinstance(v, int) and 0 <= v < cells for v in fl.start)):
            _fail(f, "flight.start", f"must be an [x, y] cell with indices 0..{cells - 1}, got {fl.start!r}")
    if not 0 < fl.tolerance < 0.5:
        _fail(f, "flight.tolerance", f"must be in (0, 0.5) m, got {fl.tolerance}")
    if not 0 <= fl.settle <= 10:
        _fail(f, "flight.settle", f"must be in [0, 10] s, got {fl.settle}")
    if not 1 <= fl.move_timeout <= 120:
        _fail(f, "flight.move_timeout", f"must be in [1, 120] s, got {fl.move_timeout}")
    for name in ("speed", "gust"):
        if not 0 <= getattr(s.wind, name) <= 20:
            _fail(f, f"wind.{name}", f"must be in [0, 20] m/s, got {getattr(s.wind, name)}")
    for name in ("gps_noise", "baro_noise", "range_noise"):
        v = getattr(s.sensors, name)
        if v is not None and not 0 <= v <= 10:
            _fail(f, f"sensors.{name}", f"must be in [0, 10] m, got {v}")
    r = s.run
    for name in ("episodes", "steps", "finds"):
        v = getattr(r, name)
        if v is not None and v < 1:
            _fail(f, f"run.{name}", f"must be at least 1, got {v}")
    if r.step_budget < 0:
        _fail(f, "run.step_budget", f"must be 0 (no budget) or a number of steps >= 1, got {r.step_budget}")
    if m.task == "non-episodic" and r.steps is None and r.finds is None and not r.step_budget:
        _fail(f, "run.steps", "or run.finds or run.step_budget is needed: a non-episodic search has no end of its own")
    e = s.expect
    for name in ("found_within_steps", "min_finds", "min_explanations"):
        v = getattr(e, name)
        if v is not None and v < 0:
            _fail(f, f"expect.{name}", f"must not be negative, got {v}")
    if s.faults is not None:
        _validate_faults(f, s.faults)
    if s.signing is not None:
        _validate_signing(f, s.signing)
    return s


def _validate_faults(f: Path, t: FaultsTable) -> None:
    from linkfaults.model import MAX_DELAY_S, parse_duration

    for name in ("loss", "duplicate", "reorder", "corrupt"):
        v = getattr(t, name)
        if not 0 <= v <= 100:
            _fail(f, f"faults.{name}", f"must be a percentage in [0, 100], got {v}")
    for name in ("latency", "jitter"):
        v = getattr(t, name)
        try:
            parse_duration(v, name)
        except XdroneError:
            _fail(f, f"faults.{name}", f"must be milliseconds (a number) or a duration such as \"100ms\" or \"0.1s\", "
                                       f"in [0, {MAX_DELAY_S:g} s], got {v!r}")
    if t.seed is not None and t.seed < 0:
        _fail(f, "faults.seed", f"must not be negative, got {t.seed}")
    g = t.gps_dropout
    if g is not None:
        if not (len(g) == 2 and all(_type_ok(v, float) and math.isfinite(v) for v in g)):
            _fail(f, "faults.gps_dropout", f"must be [after_s, duration_s] in simulated seconds, got {g!r}")
        if g[0] < 0 or g[1] <= 0:
            _fail(f, "faults.gps_dropout", f"must have after_s >= 0 and duration_s > 0, got {g!r}")


def _validate_signing(f: Path, t: SigningTable) -> None:
    from protocol.signing import check_passphrase

    if not t.passphrase:
        _fail(f, "signing.passphrase", "is missing or empty: name the passphrase the vehicle's key is made from")
    try:
        check_passphrase(t.passphrase)  # the rules of `--signing`: what MAVProxy's `signing setup` can type
    except ValueError as exc:
        _fail(f, "signing.passphrase", f"is refused: {exc}")


TABLES = {f.name: f.type for f in fields(Scenario) if f.name not in ("path", "drawn")}


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a mission file; ScenarioError (exit code 2) names the file and the field."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"mission file {p} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from None
    hints = typing.get_type_hints(Scenario)
    tables = {}
    for key, value in data.items():
        if key not in TABLES:
            raise ScenarioError(f"{p}: unknown table [{key}] (known: {', '.join(TABLES)})")
        kind = hints[key]
        # An optional table ([faults], [signing]): build its dataclass, absent stays None.
        kind = next((k for k in typing.get_args(kind) if k is not type(None)), kind)
        tables[key] = _build(kind, value, key, p)
    return validate(Scenario(**tables, path=p))
