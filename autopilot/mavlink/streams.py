"""Telemetry stream rates of one link: simulation time for the pilot, wall-clock time for the others.

Rates are kept per link, as ArduPilot keeps them per channel (its SRx_ parameters), so
MAVProxy asking for everything at 4 Hz on 14550 does not slow down the pilot's position
feed on 14540.

A link whose client asked for rates with SET_MESSAGE_INTERVAL (the pilot does, see
mavclient/vehicle_link.py) gets them in simulation time: at ``--speedup 10`` a 10 Hz stream arrives
100 times per wall-clock second, carrying 10 Hz of simulated flight, up to the wall-clock cap
(``WALL_CAP_HZ``, ``--stream-cap``) at which the link's streams are looked at.

Every other link (ground stations: MAVProxy, QGroundControl and DroneKit ask with
REQUEST_DATA_STREAM, or take the defaults, as from ArduCopter's SRx_ parameters) is *paced*: a
stream's rate is also its ceiling in wall-clock time, so at ``--speedup max`` MAVProxy's 4 Hz are
4 messages a wall-clock second (the simulated samples in between are skipped, evenly) and a slow
Python client keeps up at any speed. At ``--speedup 1`` both are the same. ``wall_cap_hz=0``
turns every wall-clock limit off (in-process tests on a fake clock).

Events (STATUSTEXT, COMMAND_ACK, MISSION_ITEM_REACHED, parameter and mission replies) are not
streams: `pacing` queues them ahead of telemetry within the link's bandwidth budget.
"""

from __future__ import annotations

import math

from autopilot.mavlink.dialect import mavlink

WALL_CAP_HZ = 200.0
"""Default wall-clock ceiling of any one stream on one link (the link's streams are looked at no
more often than this)."""

M = mavlink
DEFAULT_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 4.0,
    M.MAVLINK_MSG_ID_DISTANCE_SENSOR: 10.0,
    M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: 2.0,
    M.MAVLINK_MSG_ID_SIM_STATE: 0.0,
    M.MAVLINK_MSG_ID_SIMSTATE: 0.0,
}
"""Simulated-time rates a link starts with (what the endpoint can generate; 0 = off until asked for:
SIM_STATE and SIMSTATE carry the simulation's truth, for tests and benches)."""

# REQUEST_DATA_STREAM groups, as ArduCopter assigns its messages to them.
DATA_STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT, M.MAVLINK_MSG_ID_MISSION_CURRENT,
        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (
        M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_DISTANCE_SENSOR, M.MAVLINK_MSG_ID_BATTERY_STATUS,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, M.MAVLINK_MSG_ID_EKF_STATUS_REPORT),
}
MAX_RATE_HZ = 400.0
"""Fastest simulated-time rate a client may ask for (the physics runs at 240 Hz anyway)."""


class StreamSchedule:
    """Which telemetry messages of one link are due now."""

    def __init__(self, rates_hz: dict[int, float] | None = None, wall_cap_hz: float = WALL_CAP_HZ) -> None:
        self.defaults = dict(DEFAULT_RATES_HZ if rates_hz is None else rates_hz)
        self.period: dict[int, float] = {}
        self.next_sim: dict[int, float] = {}
        self._last_eval = -1e9
        self.min_wall = 1.0 / wall_cap_hz if wall_cap_hz and wall_cap_hz > 0 else 0.0
        self._earliest = 0.0
        self.next_wall: dict[int, float] = {}
        self.sim_rates = False
        """True once a client asked with SET_MESSAGE_INTERVAL: rates are then simulated-time only."""
        for msg_id, hz in self.defaults.items():
            self.set_rate(msg_id, hz)

    def supported(self, msg_id: int) -> bool:
        """True for messages this link can stream."""
        return msg_id in self.defaults

    def set_rate(self, msg_id: int, hz: float) -> None:
        """Stream `msg_id` at `hz` in simulation time; 0 stops it."""
        if not math.isfinite(hz) or hz <= 0:
            self.period.pop(msg_id, None)
            self.next_sim.pop(msg_id, None)
            self._earliest = 0.0
            return
        self.period[msg_id] = 1.0 / min(hz, MAX_RATE_HZ)
        self.next_sim.setdefault(msg_id, 0.0)
        self._earliest = 0.0  # re-evaluate at the next due()

    def set_interval_us(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: -1 stops, 0 restores the default; False if unsupported."""
        if not self.supported(msg_id) or not math.isfinite(interval_us):
            return False
        if interval_us == -1:
            self.set_rate(msg_id, 0.0)
        elif interval_us == 0:
            self.set_rate(msg_id, self.defaults[msg_id])
        elif interval_us > 0:
            self.set_rate(msg_id, 1e6 / interval_us)
            self.sim_rates = True
        else:
            return False
        return True

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL reply value: the interval in microseconds, -1 when stopped, 0 unknown."""
        if not self.supported(msg_id):
            return 0
        period = self.period.get(msg_id)
        return -1 if period is None else int(round(period * 1e6))

    def request_data_stream(self, stream_id: int, rate_hz: float, start: bool) -> None:
        """REQUEST_DATA_STREAM: set every message of a group (or all groups) to `rate_hz`."""
        hz = rate_hz if start else 0.0
        groups = DATA_STREAM_GROUPS.values() if stream_id == M.MAV_DATA_STREAM_ALL else (
            DATA_STREAM_GROUPS.get(stream_id, ()),)
        for group in groups:
            for msg_id in group:
                self.set_rate(msg_id, hz)

    @property
    def paced(self) -> bool:
        """True when rates are also wall-clock ceilings (every link but one that asked for simulated rates)."""
        return self.min_wall > 0 and not self.sim_rates

    def due(self, sim_t: float, wall_t: float) -> list[int] | tuple:
        """Messages to send now; advances their schedules.

        The link's streams are looked at no more than ``wall_cap_hz`` times per wall-clock second,
        which caps every stream at that rate; a sample that fell due in simulated time since the
        last look is sent once (the ones in between are skipped, evenly), never in a burst.
        On a paced link a stream is also sent no more often than its rate in wall-clock time.
        """
        if sim_t < self._earliest or wall_t - self._last_eval < self.min_wall:
            return ()  # the common case at high speedups: one comparison, no loop
        self._last_eval = wall_t
        out = []
        next_sim = self.next_sim
        paced, next_wall = self.paced, self.next_wall
        earliest = float("inf")
        for msg_id, period in self.period.items():
            nxt = next_sim[msg_id]
            if nxt - sim_t > period + 1.0:  # simulation time went backwards (vehicle reset)
                nxt = sim_t
            if paced and sim_t >= nxt:
                if wall_t < next_wall.get(msg_id, 0.0):  # due in simulated time, not yet in wall-clock time
                    if nxt < earliest:
                        earliest = nxt
                    continue
                next_wall[msg_id] = wall_t + period
            if sim_t >= nxt:
                nxt += period
                if nxt <= sim_t:
                    nxt = sim_t + period
                next_sim[msg_id] = nxt
                out.append(msg_id)
            if nxt < earliest:
                earliest = nxt
        self._earliest = earliest
        return out
