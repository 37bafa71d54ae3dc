"""Lockstep with the agent: the vehicle holds simulation time while its lockstep client decides.

ArduPilot's SITL holds its physics until the simulator answers; here the vehicle holds its own
physics until the pilot grants more simulated time, so the physics sees every pilot command at
the same simulated instant in every run (docs/interfaces.md, "Lockstep with the agent").

The client grants time with COMMAND_LONG ``MAV_CMD_USER_1`` (31010), "run until time_boot_ms T",
optionally "or until settled at this point" (wire format: protocol/lockstep.py). With the arrival
condition one grant flies a whole move, and the settle check runs here, per control step of
simulated time, so where a move counts as flown is repeatable; the point must be the vehicle's
GUIDED target, or the grant ends after one control step (the pilot then learns in one round
trip that its target was refused or lost).

The vehicle stops at the first physics batch (one control period) at or after T, sends the client
HEARTBEAT, LOCAL_POSITION_NED, DISTANCE_SENSOR, BATTERY_STATUS and (in GUIDED) POSITION_TARGET_LOCAL_NED
for that instant, then COMMAND_ACK ACCEPTED with ``result_param2`` = the time_boot_ms reached and
``progress`` = 1 if it stopped early on arrival (+ 2 if lockstep had lapsed since the client's
last grant, so the run is no longer repeatable). A grant is idempotent: a grant already done
(T reached, or the same grant that stopped early) is answered again at once with the same
snapshot; a repeat of the grant in progress gets MAV_RESULT_IN_PROGRESS. So a lost grant or a
lost answer is simply resent. The snapshot and its answer travel in one datagram (on a datagram link),
so a client that holds the clock is woken once per answer, not once per message: on a 2-core machine
each datagram to a process waiting in select() cost the vehicle about 0.2 ms of wall time.

While held the vehicle still answers every link (commands, parameters, missions, routing) and
sends a HEARTBEAT on every link each wall-clock second, so ground stations see it alive. A
client silent for ``SILENCE_S`` wall-clock seconds ends lockstep (a dead pilot or a MAVProxy
user never freezes the vehicle); the latest client to grant holds the clock.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Callable

from autopilot.mavlink.dialect import mavlink as M
from protocol.lockstep import ARRIVED, GRANT_CMD, LAPSED, OFF_TARGET, Grant, parse_grant

__all__ = ["Lockstep", "GRANT_CMD", "SILENCE_S"]

SILENCE_S = 5.0
"""Wall-clock seconds without a datagram from the client after which the vehicle runs free."""
HEARTBEAT_S = 1.0
"""Wall-clock period of the heartbeats sent on every link while held."""
HISTORY = 64
"""Completed grants remembered, so an old grant that arrives late is recognised (and not run again)."""
SNAPSHOT = (M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_DISTANCE_SENSOR,
            M.MAVLINK_MSG_ID_BATTERY_STATUS, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED)
"""What the client gets at the end of each grant, before the COMMAND_ACK (the battery too: a client in lockstep
needs no streams, and a streamed battery sample's instant depends on wall-clock pacing)."""
COPIES = 2
"""The snapshot and its answer go out twice, each copy one datagram: on a link losing 20 % of packets both
copies are lost in 1 answer of 25 (each miss costs the client a resend, about 200 bytes a grant)."""


class Lockstep:
    """The clock-holding state of one vehicle endpoint (driven by the runner between physics batches)."""

    def __init__(self, endpoint, clock: Callable[[], float] = time.monotonic, silence_s: float = SILENCE_S) -> None:
        self.ep = endpoint
        self.v = endpoint.vehicle
        self.clock = clock
        self.silence_s = silence_s
        self.active = False
        """True while a client holds the clock (the vehicle runs only within its grants)."""
        self.grant: Grant | None = None
        self.running = False
        """True while the current grant is being run (its end not reached yet)."""
        self.client = None
        """(peer, system, component) of the client."""
        self._done: deque[Grant] = deque(maxlen=HISTORY)
        self._progress = 0
        self._boot_deadline: float | None = None
        self._settled_since: float | None = None
        self._last_hb = -1e9
        self._ran_free = False
        self._heard = 0.0
        self._start_s = 0.0
        self._ctrl_dt = getattr(self.v, "ctrl_dt", 1.0 / 60.0)
        self.stats = {"grants": 0, "repeats": 0, "stale": 0, "lapses": 0}

    # ------------------------------------------------------------ from the runner
    def hold_at_boot(self, wait_s: float) -> None:
        """Hold simulation time from boot until a client grants, for at most `wait_s` wall-clock seconds."""
        if wait_s > 0:
            self.active = True
            self._boot_deadline = self.clock() + wait_s

    def holding(self) -> bool:
        """True when the runner must not step the physics now."""
        return self.active and not self.running

    def after_batch(self) -> None:
        """Called after each physics batch: ends the grant when its time or its arrival has come."""
        if not self.active:
            self._ran_free = True
            return
        if not self.running:
            return
        g = self.grant
        v = self.v
        if g.early_stop:
            if v.time_s - self._start_s >= self._ctrl_dt - 1e-9:  # the mode has taken what came before the grant
                target = v.position_target
                if target is None or abs(target[0] - g.north) > 1e-3 or abs(target[1] - g.east) > 1e-3:
                    self._finish(OFF_TARGET)
                    return
            n, e, _ = v.position_ned
            vn, ve, _ = v.velocity_ned
            if math.hypot(n - g.north, e - g.east) <= g.tolerance and math.hypot(vn, ve) <= g.max_speed:
                t = v.time_s
                if self._settled_since is None:
                    self._settled_since = t
                if t - self._settled_since >= g.settle_s - 1e-9:
                    self._finish(ARRIVED)
                    return
            else:
                self._settled_since = None
        if v.time_boot_ms >= g.until_ms:
            self._finish(0)

    def poll_held(self) -> float:
        """While held: heartbeats and the silence timeout; returns how long (wall s) the runner may wait."""
        now = self.clock()
        if now - self._last_hb >= HEARTBEAT_S:
            self._last_hb = now
            hb = self.ep.telemetry.build(M.MAVLINK_MSG_ID_HEARTBEAT)
            if hb is not None:
                self.ep.send(hb)
        if self._boot_deadline is not None:
            if now >= self._boot_deadline:
                self._end("Lockstep: no client granted time at boot, running free")
        elif self.client is not None and now - max(self.client[0].last_heard, self._heard) > self.silence_s:
            self.stats["lapses"] += 1
            self._end(f"Lockstep: client silent for {self.silence_s:g} s, running free")
        return 0.05

    # ------------------------------------------------------------ from the command handler
    def handle(self, params: tuple[float, ...], peer, msg):
        """A grant from `peer`: (MAV_RESULT, reason) to acknowledge now, or None (acknowledged when done)."""
        grant = parse_grant(params)
        if isinstance(grant, str):
            return M.MAV_RESULT_DENIED, grant
        if grant is None:
            self._end("")
            return M.MAV_RESULT_ACCEPTED, None
        if grant != self.grant and grant in self._done:
            self.stats["stale"] += 1  # an old grant come late (a duplicating or slow link): already answered
            return None
        self._boot_deadline = None
        self._heard = self.clock()  # links that do not time their peers still have the grants
        self.client = (peer, msg.get_srcSystem(), msg.get_srcComponent())
        self.active = True
        if grant == self.grant:
            self.stats["repeats"] += 1
            if self.running:
                return M.MAV_RESULT_IN_PROGRESS, None
            self._reply(self._progress)  # its answer was lost: the same answer again
            return None
        # a new grant (it replaces one in progress only when another client takes the clock)
        self.stats["grants"] += 1
        if self.grant is not None:
            self._done.append(self.grant)
        self.grant = grant
        self._settled_since = None
        self._start_s = self.v.time_s
        self.running = True
        if self.v.time_boot_ms >= grant.until_ms:
            self._finish(0)
        return None

    # ------------------------------------------------------------ internals
    def _finish(self, progress: int) -> None:
        self.running = False
        if self._ran_free:
            progress |= LAPSED
            self._ran_free = False
        self._progress = progress  # a repeat of this grant gets the same answer
        self._reply(progress)

    def _reply(self, progress: int) -> None:
        """The snapshot of this instant, then the final COMMAND_ACK, to the client: each copy in one datagram."""
        peer, sysid, compid = self.client
        ep = self.ep
        link = peer.link
        if peer not in link.peers:
            return
        msgs = [msg for msg in map(ep.telemetry.build, SNAPSHOT) if msg is not None]
        msgs.append(M.MAVLink_command_ack_message(GRANT_CMD, M.MAV_RESULT_ACCEPTED, progress, self.v.time_boot_ms,
                                                  sysid, compid))
        pacer = ep.pacers[link]
        for _ in range(COPIES):
            # packed per copy: each frame has its own sequence number (and signature timestamp)
            pacer.push(b"".join(link.pack(msg) for msg in msgs), to=peer)
        ep.stats["sent"] += COPIES * len(msgs)

    def _end(self, text: str) -> None:
        """Run free from now on (a later grant takes the clock again; its answer says lockstep lapsed)."""
        self.active = False
        self.running = False
        self._boot_deadline = None
        if text:
            self.ep.statustext(M.MAV_SEVERITY_WARNING if self.client is not None else M.MAV_SEVERITY_INFO, text)
