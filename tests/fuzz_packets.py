"""Fuzz packets for the vehicle and the station, for the suite and bench/faults_fuzz.py (not product code).

`FuzzGenerator(seed).packets(n)` yields (kind, bytes) datagrams of these kinds:

- ``random``: random bytes, a fifth of them starting with a MAVLink 1 or 2 magic byte;
- ``truncated``: a valid frame cut short;
- ``oversized``: a frame whose length byte claims more than it carries, a frame with kilobytes of
  junk after it, or one datagram of up to 64 KB of frames and junk;
- ``bad_crc``: a valid frame with one to three bytes changed;
- ``wild``: a valid frame (good CRC) of the next message id of the ardupilotmega dialect in turn,
  every field random and often extreme (NaN, inf, limits); ``targeted`` the same for the
  messages the vehicle handles, addressed to it;
- ``unknown_id``, ``mavlink1``, ``signed_junk`` (the signed flag and a random signature);
- ``corrupt_decision``: a DEBUG_FLOAT_ARRAY "xrl" that docs/interfaces.md forbids (NaN, inf,
  out-of-range fields, a wrong layout version), built from a valid decision by 1-3 mutations;
- ``decision``: a valid decision, steps numbered from VALID_STEP0 so an explanation says which.

Everything comes from one `random.Random(seed)`: a seed gives the same packets every time.
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Iterator

from protocol.decision import (I_ACTION, I_CHANGE, I_CHANGE_BEFORE, I_DIST, I_EPISODE, I_FLAGS, I_FOUND, I_MEMORY, I_MOVES,
                               I_MOVES_FAILED, I_NORTH, I_OBS_MODE, I_PREV, I_PREV_BEFORE, I_Q, I_Q_HI, I_Q_LO, I_R_MAX, I_RANGE,
                               I_RO_CANDIDATES, I_RO_SPREAD, I_RO_STEPS, I_RO_SUCCESS, I_SIGMA, I_STEP, I_TASK,
                               I_VERSION, I_VISITS, I_X, I_Y, I_EAST, I_LEARNED, I_BELIEF, Decision, Estimates)
from protocol.mavlink import mavlink as M, new_codec

NAN, INF = float("nan"), float("inf")
SPECIAL_FLOATS = (NAN, INF, -INF, 3.4e38, -3.4e38, 0.0, 1e-45, -0.0)
INT_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535), "int16_t": (-32768, 32767),
              "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1),
              "int64_t": (-2**63, 2**63 - 1)}
TARGETED = [M.MAVLink_command_long_message, M.MAVLink_command_int_message, M.MAVLink_set_mode_message,
            M.MAVLink_set_position_target_local_ned_message, M.MAVLink_set_position_target_global_int_message,
            M.MAVLink_mission_count_message, M.MAVLink_mission_item_int_message, M.MAVLink_mission_item_message,
            M.MAVLink_mission_request_int_message, M.MAVLink_mission_request_list_message,
            M.MAVLink_mission_set_current_message, M.MAVLink_param_set_message, M.MAVLink_param_request_read_message,
            M.MAVLink_request_data_stream_message, M.MAVLink_file_transfer_protocol_message,
            M.MAVLink_timesync_message, M.MAVLink_heartbeat_message, M.MAVLink_mission_ack_message,
            M.MAVLink_param_request_list_message, M.MAVLink_mission_clear_all_message,
            M.MAVLink_mission_request_message]
NEVER_SENT = frozenset({M.MAVLINK_MSG_ID_SETUP_SIGNING})
"""By default: a random SETUP_SIGNING would turn signing on with a random key (accepted: no key yet, any
link); a signed vehicle's fuzz includes it (`exclude=frozenset()`): unsigned, it must be refused."""
KINDS = ("random", "truncated", "oversized", "bad_crc", "wild", "targeted", "unknown_id", "mavlink1",
         "signed_junk", "corrupt_decision", "decision")
WEIGHTS = (12, 8, 5, 10, 22, 12, 3, 4, 4, 12, 8)
VALID_STEP0 = 1_000_000
"""Valid decisions are steps VALID_STEP0, VALID_STEP0 + 1, ...; corrupt ones never use these steps."""

# (index or slice, bad values): each makes a decision invalid by docs/interfaces.md
CORRUPTIONS: list[tuple[object, tuple[float, ...]]] = [
    (I_VERSION, (0.0, 6.0, 2.5, NAN, INF, -1.0)), (I_TASK, (2.0, -1.0, 0.5, NAN)),
    (I_R_MAX, (0.0, -5.0, NAN, INF)), (I_SIGMA, (-0.1, 1.5, NAN, INF)), (I_STEP, (-1.0, 0.5, NAN, INF)),
    (I_EPISODE, (-1.0, 0.5, NAN, INF)), (I_ACTION, (4.0, -1.0, 1.5, NAN)), (I_Q, (NAN, INF, -INF)),
    (I_OBS_MODE, (4.0, -1.0, NAN)), (I_X, (-1.0, 0.5, NAN, INF)), (I_Y, (-1.0, 0.5, NAN, -INF)),
    (I_DIST, (-1.0, 0.5, NAN)), (I_CHANGE, (11.0, -11.0, 0.5, NAN)), (I_PREV, (-2.0, 4.0, 0.5, NAN)),
    (I_NORTH, (NAN, INF, -INF)), (I_EAST, (NAN, INF)), (I_RANGE, (NAN, INF, -1.0)), (I_FOUND, (-1.0, 0.5, NAN)),
    (I_FLAGS, (64.0, -1.0, 0.5, NAN)), (I_MOVES, (-1.0, 0.5, NAN)), (I_MOVES_FAILED, (-1.0, 0.5, NAN)),
    (I_CHANGE_BEFORE, (11.0, -11.0, 0.5, NAN)), (I_PREV_BEFORE, (-2.0, 4.0, 0.5, NAN)),
    (I_BELIEF, (-1.0, NAN, -INF)),  # invalid for every one of the six (shares 0..100, count and moves >= 0)
]
BLOCK_CORRUPTIONS: dict[int, list[tuple[object, tuple[float, ...]]]] = {
    1: [(I_RO_SUCCESS, (1.5, -0.1, NAN, INF)), (I_RO_STEPS, (-2.0, INF, NAN)), (I_RO_SPREAD, (NAN, 2.0, -0.5)),
        (I_RO_CANDIDATES, (-1.0, 0.5, NAN))],
    2: [(I_Q_LO, (NAN, INF)), (I_Q_HI, (NAN, -INF)), (I_VISITS, (-1.0, 0.5, NAN))],
    4: [(I_MEMORY, (1.5, -0.1, NAN))],
    8: [(I_LEARNED, (1.5, -0.1, NAN))],
}


def fields(cls) -> list[tuple[str, str, int]]:
    """(name, type, array length or 0) of a message class, in constructor order.

    pymavlink lists `fieldtypes` in constructor order but `array_lengths` in wire order.
    """
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths or [0] * len(cls.ordered_fieldnames)))
    return [(name, ftype, lengths[name]) for name, ftype in zip(cls.fieldnames, cls.fieldtypes)]


class FuzzGenerator:
    """Seeded fuzz datagrams; `counts` says how many of each kind were made, `ids` which message ids."""

    def __init__(self, seed: int = 0, system: int = 250, target_system: int = 1,
                 exclude: frozenset[int] | set[int] = NEVER_SENT) -> None:
        self.rng = random.Random(seed)
        self.enc = new_codec(system, 1)
        self.enc1 = new_codec(system, 2)
        self.target_system = target_system
        self.classes = [M.mavlink_map[i] for i in sorted(M.mavlink_map) if i not in exclude]
        self._next_class = 0
        self.counts = dict.fromkeys(KINDS, 0)
        self.ids: set[int] = set()
        self.valid_steps = 0

    # -- values -------------------------------------------------------------------------------
    def value(self, ftype: str):
        rng = self.rng
        if ftype in ("float", "double"):
            return rng.choice(SPECIAL_FLOATS) if rng.random() < 0.3 else rng.uniform(-1e6, 1e6)
        lo, hi = INT_RANGES[ftype]
        return rng.choice((lo, hi, 0, 1)) if rng.random() < 0.3 else rng.randint(lo, hi)

    def message(self, cls, targeted: bool = False):
        """An instance of `cls` with random (often extreme) field values."""
        rng = self.rng
        values = []
        for name, ftype, length in fields(cls):
            if name == "target_system":
                values.append(self.target_system if targeted or rng.random() < 0.7 else rng.randrange(256))
            elif name == "target_component":
                values.append(rng.choice((0, 1)) if targeted or rng.random() < 0.7 else rng.randrange(256))
            elif ftype == "char":
                n = rng.randrange(0, (length or 1) + 1)
                values.append(bytes(rng.randrange(256) if rng.random() < 0.2 else rng.randrange(32, 127)
                                    for _ in range(n)))
            elif length:
                values.append([self.value(ftype) for _ in range(length)])
            else:
                values.append(self.value(ftype))
        return cls(*values)

    def pack(self, msg, mavlink1: bool = False) -> bytes | None:
        try:
            return bytes(msg.pack(self.enc1 if mavlink1 else self.enc, force_mavlink1=mavlink1))
        except Exception:  # a value pymavlink itself cannot pack (e.g. NaN into an int field)
            return None
        finally:
            enc = self.enc1 if mavlink1 else self.enc
            enc.seq = (enc.seq + 1) & 0xFF

    def frame(self, targeted: bool = False) -> bytes:
        """A valid frame: of the next message id in turn, or (targeted) of a message the vehicle handles."""
        for _ in range(20):
            if targeted:
                cls = self.rng.choice(TARGETED)
            else:
                cls = self.classes[self._next_class % len(self.classes)]
            buf = self.pack(self.message(cls, targeted))
            if buf is not None:
                if not targeted:
                    self._next_class += 1
                self.ids.add(cls.id)
                return buf
        self._next_class += 1  # this id would not pack with random values: zeros always do
        return bytes(cls(*[b"" if t == "char" else [0] * n if n else 0 for _name, t, n in fields(cls)]).pack(self.enc))

    # -- decisions ----------------------------------------------------------------------------
    def valid_decision(self, step: int) -> Decision:
        """A decision docs/interfaces.md allows, with random fields and random carried blocks."""
        rng = self.rng
        flags = rng.randrange(16)
        probs = lambda: tuple(rng.random() for _ in range(4))  # noqa: E731
        est = Estimates(
            rollout_success=probs() if flags & 1 else None,
            rollout_steps=tuple(rng.choice((NAN, rng.uniform(0, 200))) for _ in range(4)) if flags & 1 else None,
            rollout_spread=probs() if flags & 1 else None, rollout_candidates=rng.randrange(0, 2000) if flags & 1 else 0,
            q_bounds=tuple(sorted((rng.uniform(-200, 200), rng.uniform(-200, 200)))) if flags & 2 else None,
            training_visits=rng.randrange(0, 10**6) if flags & 2 else 0,
            memory=probs() if flags & 4 else None, learned=probs() if flags & 8 else None)
        mode = rng.randrange(4)  # paper, history, history2, belief
        history, history2 = mode >= 1, mode == 2
        belief = (*(rng.randrange(101) for _ in range(4)), rng.randrange(1, 1601), rng.randrange(79)) if mode == 3 else ()
        moves = rng.randrange(0, 500)
        return Decision(step=step, action=rng.randrange(4), q=tuple(rng.uniform(-200, 200) for _ in range(4)),
                        r_max=rng.choice((100.0, 1.0, 10.0)), task=rng.randrange(2), sigma=rng.random(),
                        episode=rng.randrange(0, 1000), obs_mode=mode, x_cell=rng.randrange(40),
                        y_cell=rng.randrange(40), distance_bin=rng.randrange(0, 60),
                        last_change=rng.randrange(-10, 11) if history else 0,
                        prev_action=rng.randrange(-1, 4) if history else -1,
                        last_change_before=rng.randrange(-10, 11) if history2 else 0,
                        prev_action_before=rng.randrange(-1, 4) if history2 else -1, north=rng.uniform(0, 40),
                        east=rng.uniform(0, 40), range_m=rng.uniform(0, 60), found=rng.randrange(0, 50),
                        time_usec=rng.randrange(2**63), estimates=est, moves=moves, belief=belief,
                        moves_failed=rng.randrange(0, moves + 1))

    def corrupt_floats(self) -> list[float]:
        """The 58 floats of a valid decision with 1-3 corruptions (steps stay below VALID_STEP0)."""
        rng = self.rng
        decision = self.valid_decision(rng.randrange(0, VALID_STEP0))
        data = decision.to_floats()
        choices = list(CORRUPTIONS)
        for bit, extra in BLOCK_CORRUPTIONS.items():
            if decision.estimates.flags & bit:
                choices += extra
        for _ in range(rng.randrange(1, 4)):
            where, bad = rng.choice(choices)
            value = rng.choice(bad)
            if where == I_MOVES_FAILED and value == -1.0 and rng.random() < 0.5:
                value = data[I_MOVES] + 1  # more failed moves than moves
            if isinstance(where, slice):
                data[where.start + rng.randrange(where.stop - where.start)] = value
            else:
                data[where] = value
        return data

    def decision_frame(self, data: list[float], time_usec: int) -> bytes:
        name = b"xrl"
        return bytes(M.MAVLink_debug_float_array_message(time_usec, name, 0, data).pack(self.enc))

    # -- datagrams ----------------------------------------------------------------------------
    def datagram(self, kind: str) -> bytes:
        """One datagram of `kind`."""
        rng = self.rng
        if kind == "random":
            buf = bytearray(rng.randbytes(rng.randrange(1, 300)))
            if rng.random() < 0.2:
                buf[0] = rng.choice((0xFD, 0xFE))
            return bytes(buf)
        if kind == "truncated":
            buf = self.frame(rng.random() < 0.5)
            return buf[: rng.randrange(1, len(buf))]
        if kind == "oversized":
            r = rng.random()
            buf = bytearray(self.frame(rng.random() < 0.5))
            if r < 0.4:
                if buf[1] < 255:
                    buf[1] = rng.randrange(buf[1] + 1, 256)  # claims more payload than it carries
                    return bytes(buf)
                return bytes(buf[: -rng.randrange(1, 20)])  # a full payload: carry less than it claims
            if r < 0.8:
                return bytes(buf) + rng.randbytes(rng.randrange(1000, 9000))
            out = bytearray()
            while len(out) < rng.randrange(9000, 65000):
                out += self.frame() if rng.random() < 0.5 else rng.randbytes(rng.randrange(1, 300))
            return bytes(out[:65000])
        if kind == "bad_crc":
            buf = bytearray(self.frame(rng.random() < 0.5))
            for _ in range(rng.randrange(1, 4)):
                i = rng.randrange(len(buf))
                buf[i] = (buf[i] + rng.randrange(1, 256)) & 0xFF
            return bytes(buf)
        if kind in ("wild", "targeted"):
            return self.frame(kind == "targeted")
        if kind == "unknown_id":
            buf = bytearray(self.frame())
            buf[7:10] = struct.pack("<I", rng.randrange(20000, 2**24))[:3]
            return bytes(buf)
        if kind == "mavlink1":
            for _ in range(20):
                cls = rng.choice(TARGETED if rng.random() < 0.5 else self.classes)
                if cls.id < 256:
                    buf = self.pack(self.message(cls, True), mavlink1=True)
                    if buf is not None:
                        return buf
            return self.frame(True)
        if kind == "signed_junk":
            buf = bytearray(self.frame(rng.random() < 0.5))
            buf[2] |= M.MAVLINK_IFLAG_SIGNED
            return bytes(buf) + rng.randbytes(13)
        if kind == "corrupt_decision":
            return self.decision_frame(self.corrupt_floats(), rng.randrange(2**63))
        if kind == "decision":
            d = self.valid_decision(VALID_STEP0 + self.valid_steps)
            self.valid_steps += 1
            return bytes(d.encode().pack(self.enc))
        raise ValueError(f"unknown fuzz kind {kind!r}")

    def packets(self, n: int, kinds: tuple[str, ...] = KINDS,
                weights: tuple[int, ...] | None = None) -> Iterator[tuple[str, bytes]]:
        """`n` (kind, datagram) pairs, kinds drawn with `weights` (default WEIGHTS over KINDS)."""
        if weights is None:
            weights = tuple(WEIGHTS[KINDS.index(k)] for k in kinds)
        for _ in range(n):
            kind = self.rng.choices(kinds, weights)[0]
            buf = self.datagram(kind)
            self.counts[kind] += 1
            yield kind, buf


def is_finite_decision(data: list[float]) -> bool:
    """True when every float a decision carries is finite (a quick property for the tests' own checks)."""
    return all(math.isfinite(v) for v in data)
