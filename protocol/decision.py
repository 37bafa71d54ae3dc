"""The one encoder/decoder of the agent's decision message (DEBUG_FLOAT_ARRAY "xrl", docs/interfaces.md).

The pilot builds a `Decision` and sends `decision.encode(mav)`; the ground station and the
replay turn received messages back with `Decision.from_message(msg)`. Floats travel as float32,
so a decoded decision holds the float32 values; the station and the replay both decode from
the wire, which is why their explanations are identical.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from protocol.actions import N_ACTIONS, action_index
from protocol.mavlink import mavlink
from protocol.state import BELIEF_FIELDS, OBS_MODES, Discrete
from protocol.tasks import TASKS

DECISION_NAME = "xrl"
"""DEBUG_FLOAT_ARRAY.name of a decision."""
LAYOUT_VERSION = 5
"""Version 2 adds the carried success estimates (data[21:48]), version 3 the history2 state's step before
(data[48:50]), version 4 the belief state's values (data[50:56]), version 5 the horizon (data[56:58] and the
flags F_BUDGET, F_BATTERY); version 1-4 logs still decode, without them."""
READ_VERSIONS = (1, 2, 3, 4, 5)
N_FLOATS = 58

# Indices into DEBUG_FLOAT_ARRAY.data, as in docs/interfaces.md.
I_VERSION, I_TASK, I_R_MAX, I_SIGMA, I_STEP, I_EPISODE, I_ACTION = 0, 1, 2, 3, 4, 5, 6
I_Q = slice(7, 11)
I_OBS_MODE, I_X, I_Y, I_DIST, I_CHANGE, I_PREV = 11, 12, 13, 14, 15, 16
I_NORTH, I_EAST, I_RANGE, I_FOUND = 17, 18, 19, 20
# Version 2: estimates computed where the model is (docs/interfaces.md, "carried estimates").
I_RO_SUCCESS, I_RO_STEPS, I_RO_SPREAD = slice(21, 25), slice(25, 29), slice(29, 33)
I_RO_CANDIDATES, I_Q_LO, I_Q_HI, I_VISITS = 33, 34, 35, 36
I_MEMORY, I_LEARNED = slice(37, 41), slice(41, 45)
I_FLAGS, I_MOVES, I_MOVES_FAILED = 45, 46, 47
# Version 3: the step before of the history2 observation (0 and -1 otherwise).
I_CHANGE_BEFORE, I_PREV_BEFORE = 48, 49
# Version 4: the belief observation's values (protocol.state.BELIEF_FIELDS; 0 otherwise).
I_BELIEF = slice(50, 50 + len(BELIEF_FIELDS))
# Version 5: the horizon of the estimates (the steps the search may still take) and what limits it.
I_SECONDS_PER_MOVE, I_STEPS_LEFT = 56, 57
F_ROLLOUT, F_BOUNDS, F_MEMORY, F_LEARNED = 1, 2, 4, 8
F_BUDGET, F_BATTERY = 16, 32
"""Version 5: the mission's step budget limits the horizon; the battery's steps above its failsafe reserve do."""
ESTIMATE_FLAGS = F_ROLLOUT | F_BOUNDS | F_MEMORY | F_LEARNED
NO_STEPS = -1.0
"""Wire value of "no simulated find" in the expected-steps fields."""


def _probabilities(values: Any, what: str) -> tuple[float, ...]:
    vals = tuple(float(v) for v in values)
    if len(vals) != N_ACTIONS or not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in vals):
        raise ValueError(f"decision {what} must be {N_ACTIONS} probabilities in [0, 1], got {list(vals)!r}")
    return vals


@dataclass(frozen=True)
class Estimates:
    """Success estimates the pilot computed with the model and its training record (None = not carried)."""

    rollout_success: tuple[float, ...] | None = None
    rollout_steps: tuple[float, ...] | None = None
    """Expected steps to the find per action (NaN where no simulated rollout found it)."""
    rollout_spread: tuple[float, ...] | None = None
    rollout_candidates: int = 0
    """Mailbox positions the simulation weighed."""
    q_bounds: tuple[float, float] | None = None
    """(Qmin, Qmax) of this state over the agent's training."""
    training_visits: int = 0
    """How often training visited this state (0: the bounds are those over all states)."""
    memory: tuple[float, ...] | None = None
    learned: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.rollout_success is not None:
            _probabilities(self.rollout_success, "rollout success")
            _probabilities(self.rollout_spread or (0.0,) * N_ACTIONS, "rollout spread")
            steps = tuple(self.rollout_steps or (math.nan,) * N_ACTIONS)
            if len(steps) != N_ACTIONS or any(math.isinf(v) or v < 0 for v in steps if not math.isnan(v)):
                raise ValueError(f"decision expected steps must be {N_ACTIONS} numbers >= 0 or NaN, got {list(steps)!r}")
        if self.q_bounds is not None:
            lo, hi = (float(v) for v in self.q_bounds)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"decision training Q bounds must be finite with Qmin <= Qmax, got {self.q_bounds!r}")
        if self.memory is not None:
            _probabilities(self.memory, "memory estimates")
        if self.learned is not None:
            _probabilities(self.learned, "learned estimates")

    @property
    def flags(self) -> int:
        """Bit set of the blocks carried (F_ROLLOUT | F_BOUNDS | F_MEMORY | F_LEARNED)."""
        return ((F_ROLLOUT if self.rollout_success is not None else 0) | (F_BOUNDS if self.q_bounds is not None else 0)
                | (F_MEMORY if self.memory is not None else 0) | (F_LEARNED if self.learned is not None else 0))

    def write(self, data: list[float]) -> None:
        """Fill data[21:46] (absent blocks stay 0 and their flag unset)."""
        data[I_FLAGS] = float(self.flags)
        if self.rollout_success is not None:
            data[I_RO_SUCCESS] = list(self.rollout_success)
            data[I_RO_STEPS] = [NO_STEPS if math.isnan(v) else v for v in (self.rollout_steps or (math.nan,) * N_ACTIONS)]
            data[I_RO_SPREAD] = list(self.rollout_spread or (0.0,) * N_ACTIONS)
            data[I_RO_CANDIDATES] = float(self.rollout_candidates)
        if self.q_bounds is not None:
            data[I_Q_LO], data[I_Q_HI] = (float(v) for v in self.q_bounds)
            data[I_VISITS] = float(self.training_visits)
        if self.memory is not None:
            data[I_MEMORY] = list(self.memory)
        if self.learned is not None:
            data[I_LEARNED] = list(self.learned)

    @classmethod
    def read(cls, data: list[float]) -> Estimates:
        """The blocks data[21:46] carries, by its flags."""
        flags = _as_int(data[I_FLAGS], "estimate flags")
        top = 64 if data[I_VERSION] >= 5 else 16
        if not 0 <= flags < top:
            raise ValueError(f"decision estimate flags must be 0..{top - 1}, got {flags}")
        ro = flags & F_ROLLOUT
        return cls(
            rollout_success=tuple(float(v) for v in data[I_RO_SUCCESS]) if ro else None,
            rollout_steps=tuple(math.nan if v == NO_STEPS else float(v) for v in data[I_RO_STEPS]) if ro else None,
            rollout_spread=tuple(float(v) for v in data[I_RO_SPREAD]) if ro else None,
            rollout_candidates=_as_int(data[I_RO_CANDIDATES], "rollout candidates") if ro else 0,
            q_bounds=(float(data[I_Q_LO]), float(data[I_Q_HI])) if flags & F_BOUNDS else None,
            training_visits=_as_int(data[I_VISITS], "training visits") if flags & F_BOUNDS else 0,
            memory=tuple(float(v) for v in data[I_MEMORY]) if flags & F_MEMORY else None,
            learned=tuple(float(v) for v in data[I_LEARNED]) if flags & F_LEARNED else None,
        )


AT_LEAST_ZERO = ((I_EPISODE, "episode"), (I_X, "x cell"), (I_Y, "y cell"), (I_DIST, "distance bin"),
                 (I_FOUND, "mailboxes found"), (I_RANGE, "range"))
FINITE = ((I_NORTH, "north"), (I_EAST, "east"), (I_RANGE, "range"))


def check_ranges(data: Sequence[float]) -> None:
    """ValueError naming the field when the 58 floats break a range of docs/interfaces.md (the fuzz campaign's finds)."""
    if len(data) != N_FLOATS:
        raise ValueError(f"a decision has {N_FLOATS} floats, got {len(data)}")
    for i, what in FINITE:
        if not math.isfinite(data[i]):
            raise ValueError(f"decision {what} must be a finite number, got {data[i]!r}")
    for i, what in AT_LEAST_ZERO:
        if not data[i] >= 0:  # False for NaN too
            raise ValueError(f"decision {what} must be >= 0, got {data[i]!r}")
    _check_memory(data, I_CHANGE, I_PREV, "")
    if data[I_VERSION] >= 3:
        _check_memory(data, I_CHANGE_BEFORE, I_PREV_BEFORE, " before")
    if data[I_VERSION] >= 4:
        _check_belief(data[I_BELIEF])
    if data[I_VERSION] < 2 or not math.isfinite(data[I_FLAGS]):
        return  # version 1 carries nothing further; bad flags are the decoder's to report
    if not data[I_MOVES] >= 0:
        raise ValueError(f"decision moves flown must be >= 0, got {data[I_MOVES]!r}")
    flags = int(data[I_FLAGS])
    if flags & F_ROLLOUT:
        steps = data[I_RO_STEPS]
        if not all(v == NO_STEPS or (math.isfinite(v) and v >= 0) for v in steps):
            raise ValueError(f"decision expected steps must be >= 0 or {NO_STEPS:g} (none), got {list(steps)!r}")
        if not data[I_RO_CANDIDATES] >= 0:
            raise ValueError(f"decision rollout candidates must be >= 0, got {data[I_RO_CANDIDATES]!r}")
    if flags & F_BOUNDS and not data[I_VISITS] >= 0:
        raise ValueError(f"decision training visits must be >= 0, got {data[I_VISITS]!r}")
    if data[I_VERSION] >= 5:
        _check_horizon(data, flags)


def _check_horizon(data: Sequence[float], flags: int) -> None:
    """Version 5: seconds per move >= 0, steps left 0 (not given) or a whole number >= 1, required by a limit flag."""
    if not (math.isfinite(data[I_SECONDS_PER_MOVE]) and data[I_SECONDS_PER_MOVE] >= 0):
        raise ValueError(f"decision seconds per move must be a number >= 0, got {data[I_SECONDS_PER_MOVE]!r}")
    left = data[I_STEPS_LEFT]
    if not (float(left).is_integer() and left >= 0):  # False for NaN and inf too
        raise ValueError(f"decision steps left must be a whole number >= 0, got {left!r}")
    if flags & (F_BUDGET | F_BATTERY) and left < 1:
        raise ValueError(f"decision flags {flags} say a limit sets the horizon, but steps left is {left!r}")


def _check_memory(data: Sequence[float], i_change: int, i_prev: int, before: str) -> None:
    """One remembered step: a range change in -10..10 dm and an action index or -1."""
    if not -10 <= data[i_change] <= 10:
        raise ValueError(f"decision last distance change{before} must lie in -10..10, got {data[i_change]!r}")
    if not -1 <= data[i_prev] < N_ACTIONS:
        raise ValueError(f"decision previous action{before} must be -1..{N_ACTIONS - 1}, got {data[i_prev]!r}")


def _check_belief(values: Sequence[float]) -> None:
    """The belief's values: four shares in 0..100 %, a candidate count >= 0 and a mean distance >= 0 (all 0: none)."""
    *shares, count, moves = (float(v) for v in values)
    if not all(0 <= v <= 100 for v in shares):
        raise ValueError(f"decision belief shares must lie in 0..100 %, got {shares!r}")
    if not (count >= 0 and moves >= 0):
        raise ValueError(f"decision belief candidates and expected moves must be >= 0, got {count!r} and {moves!r}")


def state_fields(state: Discrete) -> dict:
    """A discrete state as the keyword arguments of `Decision` (x_cell ... prev_action_before, belief)."""
    return {"x_cell": state.x, "y_cell": state.y, "distance_bin": state.d, "last_change": state.delta,
            "prev_action": state.prev_action, "last_change_before": state.delta_before,
            "prev_action_before": state.prev_action_before, "belief": tuple(state.belief)}


def _choices(names: tuple[str, ...]) -> str:
    return " or ".join(f"{i} ({name})" for i, name in enumerate(names))


def _as_int(value: float, what: str) -> int:
    if not float(value).is_integer():  # False for NaN and inf too
        raise ValueError(f"decision field {what} must be a whole number, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class Decision:
    """One decision of the agent: its state, the four Q-values and the chosen action."""

    step: int
    action: int
    q: tuple[float, ...]
    r_max: float
    task: int = 0
    sigma: float = 0.0
    episode: int = 0
    obs_mode: int = 0
    x_cell: int = 0
    y_cell: int = 0
    distance_bin: int = 0
    last_change: int = 0
    prev_action: int = -1
    north: float = 0.0
    east: float = 0.0
    range_m: float = 0.0
    found: int = 0
    time_usec: int = 0
    last_change_before: int = 0
    """history2: the range change of the step before (decimetres; version 3, data[48])."""
    prev_action_before: int = -1
    """history2: the action of the step before (-1 for none; version 3, data[49])."""
    belief: tuple[int, ...] = ()
    """belief: the BELIEF_FIELDS values (version 4, data[50:56]); empty in the other modes."""
    estimates: Estimates = field(default_factory=Estimates)
    moves: int = 0
    """Moves flown so far in this flight (the pilot's count behind sigma)."""
    moves_failed: int = 0
    """Of those, moves that did not end in the intended cell (refused, drifted, timed out)."""
    seconds_per_move: float = 0.0
    """Mean simulated seconds per move flown so far (0: not known yet; version 5, data[56])."""
    steps_left: int = 0
    """The horizon of this decision's estimates: steps the search may still take (0: not given; version 5, data[57])."""
    budget_limited: bool = False
    """The mission's step budget sets steps_left (flag F_BUDGET, version 5)."""
    battery_limited: bool = False
    """The battery's steps above its failsafe reserve set steps_left (flag F_BATTERY, version 5)."""
    version: int = field(default=LAYOUT_VERSION)

    def __post_init__(self) -> None:
        action_index(self.action)  # raises ValueError for an unknown action
        if len(self.q) != N_ACTIONS:
            raise ValueError(f"a decision carries {N_ACTIONS} Q-values, got {len(self.q)}")
        if not all(math.isfinite(v) for v in self.q):
            raise ValueError(f"decision Q-values must be finite, got {list(self.q)!r}")
        if not (math.isfinite(self.r_max) and self.r_max > 0):
            raise ValueError(f"decision R_M must be a positive number, got {self.r_max!r}")
        if not (math.isfinite(self.sigma) and 0 <= self.sigma <= 1):
            raise ValueError(f"decision sigma must lie in [0, 1], got {self.sigma!r}")
        if self.task not in range(len(TASKS)):
            raise ValueError(f"decision task must be {_choices(TASKS)}, got {self.task!r}")
        if self.obs_mode not in range(len(OBS_MODES)):
            raise ValueError(f"decision observation mode must be {_choices(OBS_MODES)}, got {self.obs_mode!r}")
        if self.version not in READ_VERSIONS:
            raise ValueError(f"unsupported decision layout version {self.version} (this build reads {READ_VERSIONS})")
        if self.version < 3 and (OBS_MODES[self.obs_mode] == "history2" or self.last_change_before
                                 or self.prev_action_before != -1):
            raise ValueError(f"decision layout version {self.version} has no history2 state (version 3 has)")
        if self.version < 4 and (OBS_MODES[self.obs_mode] == "belief" or self.belief):
            raise ValueError(f"decision layout version {self.version} has no belief state (version 4 has)")
        if self.belief and len(self.belief) != len(BELIEF_FIELDS):
            raise ValueError(f"a decision's belief has {len(BELIEF_FIELDS)} values, got {len(self.belief)}")
        if not 0 <= self.moves_failed <= self.moves:
            raise ValueError(f"decision failed moves must lie in 0..moves, got {self.moves_failed} of {self.moves}")
        if self.step < 0:
            raise ValueError(f"decision step must be >= 0, got {self.step}")
        if not (math.isfinite(self.seconds_per_move) and self.seconds_per_move >= 0):
            raise ValueError(f"decision seconds per move must be a number >= 0, got {self.seconds_per_move!r}")
        if self.steps_left < 0 or ((self.budget_limited or self.battery_limited) and self.steps_left < 1):
            raise ValueError(f"decision steps left must be >= 0 (>= 1 when a limit sets it), got {self.steps_left}")
        if self.version < 5 and (self.seconds_per_move or self.steps_left or self.budget_limited
                                 or self.battery_limited):
            raise ValueError(f"decision layout version {self.version} has no horizon (version 5 has)")

    @property
    def state(self) -> Discrete:
        """The discrete state the agent decided in (with the step before, in history2 mode)."""
        return Discrete(self.x_cell, self.y_cell, self.distance_bin, self.last_change, self.prev_action,
                        self.last_change_before, self.prev_action_before, tuple(self.belief))

    @property
    def state_key(self) -> tuple[int, ...]:
        """Key of the per-state normalisation: (x, y, distance) in paper mode, plus (change, prev) per step the
        mode remembers (one in history and belief mode, two in history2), plus the belief's values."""
        return self.state.key(OBS_MODES[self.obs_mode])

    @property
    def task_name(self) -> str:
        """'episodic' or 'non-episodic'."""
        return TASKS[self.task]

    def to_floats(self) -> list[float]:
        """The 58 floats of DEBUG_FLOAT_ARRAY.data."""
        data = [0.0] * N_FLOATS
        data[I_VERSION] = float(self.version)
        data[I_TASK] = float(self.task)
        data[I_R_MAX] = float(self.r_max)
        data[I_SIGMA] = float(self.sigma)
        data[I_STEP] = float(self.step)
        data[I_EPISODE] = float(self.episode)
        data[I_ACTION] = float(self.action)
        data[I_Q] = [float(v) for v in self.q]
        data[I_OBS_MODE] = float(self.obs_mode)
        data[I_X], data[I_Y], data[I_DIST] = float(self.x_cell), float(self.y_cell), float(self.distance_bin)
        data[I_CHANGE], data[I_PREV] = float(self.last_change), float(self.prev_action)
        data[I_NORTH], data[I_EAST], data[I_RANGE] = float(self.north), float(self.east), float(self.range_m)
        data[I_FOUND] = float(self.found)
        if self.version >= 2:
            self.estimates.write(data)
            data[I_MOVES], data[I_MOVES_FAILED] = float(self.moves), float(self.moves_failed)
        if self.version >= 3:
            data[I_CHANGE_BEFORE], data[I_PREV_BEFORE] = float(self.last_change_before), float(self.prev_action_before)
        if self.version >= 4 and self.belief:
            data[I_BELIEF] = [float(v) for v in self.belief]
        if self.version >= 5:
            data[I_SECONDS_PER_MOVE], data[I_STEPS_LEFT] = float(self.seconds_per_move), float(self.steps_left)
            data[I_FLAGS] += (F_BUDGET if self.budget_limited else 0) + (F_BATTERY if self.battery_limited else 0)
        return data

    def encode(self, mav: Any = None) -> Any:
        """The DEBUG_FLOAT_ARRAY message (a pymavlink message object); `mav` is a MAVLink or mavfile, optional."""
        args = (int(self.time_usec), DECISION_NAME.encode(), int(self.step) % 65536, self.to_floats())
        mav = getattr(mav, "mav", mav)
        if mav is not None:
            return mav.debug_float_array_encode(*args)
        return mavlink.MAVLink_debug_float_array_message(*args)

    to_mavlink = encode

    def send(self, mav: Any) -> None:
        """Send the decision on a pymavlink connection (mavfile) or MAVLink object."""
        mav = getattr(mav, "mav", mav)
        mav.send(self.encode(mav))

    @classmethod
    def from_floats(cls, data: list[float], time_usec: int = 0) -> Decision:
        """Decode the 58 floats of DEBUG_FLOAT_ARRAY.data; ValueError when they are not a decision."""
        if len(data) != N_FLOATS:
            raise ValueError(f"a decision has {N_FLOATS} floats, got {len(data)}")
        version = _as_int(data[I_VERSION], "version")
        if version not in READ_VERSIONS:
            raise ValueError(f"unsupported decision layout version {data[I_VERSION]!r} (this build reads {READ_VERSIONS})")
        check_ranges(data)
        v2, v3, v4, v5 = version >= 2, version >= 3, version >= 4, version >= 5
        flags = _as_int(data[I_FLAGS], "estimate flags") if v5 else 0
        obs_mode = _as_int(data[I_OBS_MODE], "observation mode")
        return cls(
            step=_as_int(data[I_STEP], "step"),
            action=_as_int(data[I_ACTION], "action"),
            q=tuple(float(v) for v in data[I_Q]),
            r_max=float(data[I_R_MAX]),
            task=_as_int(data[I_TASK], "task"),
            sigma=float(data[I_SIGMA]),
            episode=_as_int(data[I_EPISODE], "episode"),
            obs_mode=obs_mode,
            x_cell=_as_int(data[I_X], "x cell"),
            y_cell=_as_int(data[I_Y], "y cell"),
            distance_bin=_as_int(data[I_DIST], "distance bin"),
            last_change=_as_int(data[I_CHANGE], "last distance change"),
            prev_action=_as_int(data[I_PREV], "previous action"),
            north=float(data[I_NORTH]),
            east=float(data[I_EAST]),
            range_m=float(data[I_RANGE]),
            found=_as_int(data[I_FOUND], "mailboxes found"),
            time_usec=int(time_usec),
            estimates=Estimates.read(data) if v2 else Estimates(),
            moves=_as_int(data[I_MOVES], "moves flown") if v2 else 0,
            moves_failed=_as_int(data[I_MOVES_FAILED], "failed moves") if v2 else 0,
            last_change_before=_as_int(data[I_CHANGE_BEFORE], "last distance change before") if v3 else 0,
            prev_action_before=_as_int(data[I_PREV_BEFORE], "previous action before") if v3 else -1,
            belief=tuple(_as_int(v, "belief value") for v in data[I_BELIEF])
            if v4 and obs_mode == OBS_MODES.index("belief") else (),
            seconds_per_move=float(data[I_SECONDS_PER_MOVE]) if v5 else 0.0,
            steps_left=int(data[I_STEPS_LEFT]) if v5 else 0,
            budget_limited=bool(flags & F_BUDGET),
            battery_limited=bool(flags & F_BATTERY),
            version=version,
        )

    @classmethod
    def from_message(cls, msg: Any) -> Decision:
        """Decode a received DEBUG_FLOAT_ARRAY "xrl"; ValueError for any other message or a bad payload."""
        if not is_decision(msg):
            raise ValueError(f"not a decision message: {msg.get_type()} {getattr(msg, 'name', '')!r}")
        return cls.from_floats(list(msg.data), int(msg.time_usec))


def array_name(msg: Any) -> str | None:
    """The name of a DEBUG_FLOAT_ARRAY ("xrl", "xrl+"), or None for any other message."""
    if msg is None or msg.get_type() != "DEBUG_FLOAT_ARRAY":
        return None
    name = msg.name
    if isinstance(name, bytes):
        name = name.split(b"\0", 1)[0].decode("ascii", "replace")
    return name


def is_decision(msg: Any) -> bool:
    """True for a DEBUG_FLOAT_ARRAY named "xrl" (whatever its payload)."""
    return array_name(msg) == DECISION_NAME
