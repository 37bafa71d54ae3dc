"""COMMAND_LONG, COMMAND_INT and SET_MODE: every command is answered with a COMMAND_ACK.

Both command messages are normalised into one ``Command`` (params 1-7; for COMMAND_INT the
x/y degE7 integers become degrees in params 5/6 and z is param 7, with its frame kept).
Unknown commands are acknowledged MAV_RESULT_UNSUPPORTED; refused ones DENIED (not allowed
in this state) or FAILED (tried and could not), with a STATUSTEXT saying why, sent to the
peer that asked, unless the Vehicle has already said it: a refused Vehicle command emits its
reason through ``on_statustext`` itself (see autopilot/vehicle.py), so only refusals decided
here (malformed parameters, unknown messages) get a STATUSTEXT from this module.

MAV_CMD_USER_1 is the lockstep grant (autopilot/mavlink/lockstep.py): its COMMAND_ACK comes when
the granted simulated time has been reached, not at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.mavlink.dialect import mavlink as M
from autopilot.mavlink.lockstep import GRANT_CMD, Lockstep

# the vehicle numbers its modes as ArduCopter's custom_mode does, and the dialect names those
LOITER = M.COPTER_MODE_LOITER
FORCE_MAGIC = 21196
"""param2 of COMPONENT_ARM_DISARM that skips the checks (ArduPilot's value)."""

# COMMAND_LONG carries no frame: location commands are read as ArduPilot reads them
LONG_FRAME = M.MAV_FRAME_GLOBAL
GLOBAL_INT_FRAMES = frozenset({
    M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
RELATIVE_FRAMES = frozenset({
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})


@dataclass
class Command:
    """A command from either message, with params 1..7 and the frame of 5..7."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int
    is_int: bool

    @classmethod
    def from_long(cls, msg) -> "Command":
        """From COMMAND_LONG."""
        return cls(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                                 msg.param7), LONG_FRAME, False)

    @classmethod
    def from_int(cls, msg) -> "Command":
        """From COMMAND_INT (x, y in degE7 for global frames)."""
        scale = 1e-7 if msg.frame in GLOBAL_INT_FRAMES else 1e-4
        return cls(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, msg.x * scale, msg.y * scale,
                                 msg.z), msg.frame, True)

    def p(self, i: int) -> float:
        """Param i (1-based)."""
        return self.params[i - 1]


def vehicle_result(res) -> tuple[int, None]:
    """A Vehicle CommandResult as (MAV_RESULT, no text): the Vehicle has already sent its reason."""
    result = int(res.result)
    return (result if result <= M.MAV_RESULT_IN_PROGRESS else M.MAV_RESULT_DENIED), None


class CommandHandler:
    """Executes commands on the vehicle for the endpoint."""

    def __init__(self, endpoint) -> None:
        self.ep = endpoint
        self.v = endpoint.vehicle
        self._after = None
        self.lockstep = Lockstep(endpoint)
        """Lockstep with the agent (MAV_CMD_USER_1 grants simulated time; the runner reads it)."""
        self._table = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            M.MAV_CMD_DO_SET_MODE: self._do_set_mode,
            M.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            M.MAV_CMD_NAV_LAND: lambda c, p: vehicle_result(self.v.land()),
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda c, p: vehicle_result(self.v.rtl()),
            M.MAV_CMD_NAV_LOITER_UNLIM: lambda c, p: vehicle_result(self.v.set_mode(LOITER)),
            M.MAV_CMD_MISSION_START: self._mission_start,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            M.MAV_CMD_DO_REPOSITION: self._reposition,
            M.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            M.MAV_CMD_GET_HOME_POSITION: self._get_home,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_interval,
            M.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._capabilities,
            GRANT_CMD: self._grant,
        }
        self._msg = None

    # ------------------------------------------------------------ entry points
    def handle_long(self, peer, msg) -> None:
        """COMMAND_LONG."""
        self._run(peer, msg, Command.from_long(msg))

    def handle_int(self, peer, msg) -> None:
        """COMMAND_INT."""
        self._run(peer, msg, Command.from_int(msg))

    def handle_set_mode(self, peer, msg) -> None:
        """SET_MODE (deprecated, still sent by some clients): answered as DO_SET_MODE, as ArduPilot does."""
        if not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.ep.statustext(M.MAV_SEVERITY_WARNING, "Mode: only custom (ArduCopter) modes are supported", peer)
            self._ack(peer, msg, M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_DENIED)
            return
        result, _ = vehicle_result(self.v.set_mode(int(msg.custom_mode)))
        self._ack(peer, msg, M.MAV_CMD_DO_SET_MODE, result)

    def _run(self, peer, msg, cmd: Command) -> None:
        handler = self._table.get(cmd.command)
        if handler is None:
            self._ack(peer, msg, cmd.command, M.MAV_RESULT_UNSUPPORTED)
            return
        if any(math.isinf(v) for v in cmd.params):
            self.ep.statustext(M.MAV_SEVERITY_WARNING, f"Command {cmd.command}: infinite parameter", peer)
            self._ack(peer, msg, cmd.command, M.MAV_RESULT_DENIED)
            return
        self._after = None
        self._msg = msg
        out = handler(cmd, peer)
        if out is None:
            return  # answered later (a lockstep grant is acknowledged once its time is reached)
        result, reason = out if isinstance(out, tuple) else (out, None)
        if reason:
            sev = M.MAV_SEVERITY_WARNING if result != M.MAV_RESULT_ACCEPTED else M.MAV_SEVERITY_INFO
            self.ep.statustext(sev, reason, peer)
        self._ack(peer, msg, cmd.command, result)
        after = self._after
        if after is not None:  # a message to send once the ACK is out (REQUEST_MESSAGE)
            self._after = None
            after()

    def _ack(self, peer, msg, command: int, result: int) -> None:
        self.ep.send(M.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(),
                                                  msg.get_srcComponent()), peer)

    # ------------------------------------------------------------ commands
    def _arm_disarm(self, cmd: Command, peer):
        force = int(round(cmd.p(2))) == FORCE_MAGIC if math.isfinite(cmd.p(2)) else False
        if cmd.p(1) == 1.0:
            return vehicle_result(self.v.arm(force))
        if cmd.p(1) == 0.0:
            return vehicle_result(self.v.disarm(force))
        return M.MAV_RESULT_DENIED, f"Arm: param1 must be 0 or 1, got {cmd.p(1)!r}"

    def _do_set_mode(self, cmd: Command, peer):
        base, custom = cmd.p(1), cmd.p(2)
        if not (math.isfinite(base) and math.isfinite(custom)):
            return M.MAV_RESULT_DENIED, "Mode: mode number is not a number"
        if not int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_DENIED, "Mode: only custom (ArduCopter) modes are supported"
        return vehicle_result(self.v.set_mode(int(custom)))

    def _takeoff(self, cmd: Command, peer):
        alt = cmd.p(7)
        if not math.isfinite(alt):
            return M.MAV_RESULT_DENIED, "Takeoff: altitude is not a number"
        if cmd.is_int and cmd.frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
            alt -= self.v.home.alt_msl_m  # an MSL altitude: make it relative to home
        return vehicle_result(self.v.takeoff(alt))

    def _mission_start(self, cmd: Command, peer):
        first = cmd.p(1)
        return vehicle_result(self.v.start_mission(int(first) if math.isfinite(first) and first > 0 else None))

    def _set_mission_current(self, cmd: Command, peer):
        seq = cmd.p(1)
        if not math.isfinite(seq) or seq < 0:
            return M.MAV_RESULT_DENIED, "Mission: bad item number"
        return vehicle_result(self.v.set_mission_current(int(seq)))

    def _reposition(self, cmd: Command, peer):
        lat, lon, alt = cmd.p(5), cmd.p(6), cmd.p(7)
        change_mode = math.isfinite(cmd.p(2)) and int(cmd.p(2)) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if not (math.isfinite(lat) and math.isfinite(lon)) or not (-90 <= lat <= 90 and -180 <= lon <= 180):
            return M.MAV_RESULT_DENIED, "Reposition: latitude/longitude out of range"
        if math.isfinite(alt) and cmd.frame not in RELATIVE_FRAMES:
            alt -= self.v.home.alt_msl_m  # the Vehicle takes the altitude above home
        yaw = cmd.p(4) if math.isfinite(cmd.p(4)) else None
        return vehicle_result(self.v.reposition(lat, lon, alt if math.isfinite(alt) else None, yaw,
                                                bool(change_mode)))

    def _change_speed(self, cmd: Command, peer):
        speed = cmd.p(2)
        if not math.isfinite(speed) or speed == -1:
            return M.MAV_RESULT_ACCEPTED  # -1: no change
        if not 0.2 <= speed <= 20.0:
            return M.MAV_RESULT_DENIED, f"Change speed: {speed:g} m/s is out of range 0.2..20"
        try:
            self.v.params.set("WPNAV_SPEED", speed * 100.0)
        except ValueError as exc:
            return M.MAV_RESULT_DENIED, f"Change speed: {exc}"
        return M.MAV_RESULT_ACCEPTED

    def _get_home(self, cmd: Command, peer):
        self._after = lambda: self.ep.send(self.ep.telemetry.home_position(), peer)
        return M.MAV_RESULT_ACCEPTED

    def _msg_id(self, value: float) -> int | None:
        return int(value) if math.isfinite(value) and 0 <= value < 2**24 else None

    def _set_interval(self, cmd: Command, peer):
        msg_id = self._msg_id(cmd.p(1))
        schedule = self.ep.schedules.get(peer.link)
        if msg_id is None or schedule is None or not schedule.supported(msg_id):
            return M.MAV_RESULT_DENIED, f"Message interval: message {cmd.p(1):g} cannot be streamed"
        if not schedule.set_interval_us(msg_id, cmd.p(2)):
            return M.MAV_RESULT_DENIED, f"Message interval: bad interval {cmd.p(2)!r}"
        return M.MAV_RESULT_ACCEPTED

    def _get_interval(self, cmd: Command, peer):
        msg_id = self._msg_id(cmd.p(1))
        schedule = self.ep.schedules.get(peer.link)
        if msg_id is None or schedule is None:
            return M.MAV_RESULT_DENIED
        interval = schedule.interval_us(msg_id)
        self._after = lambda: self.ep.send(M.MAVLink_message_interval_message(msg_id, interval), peer)
        return M.MAV_RESULT_ACCEPTED

    def _request_message(self, cmd: Command, peer):
        msg_id = self._msg_id(cmd.p(1))
        if msg_id is None or not self.ep.telemetry.can_build(msg_id):
            return M.MAV_RESULT_UNSUPPORTED
        if self.ep.telemetry.build(msg_id) is None:
            return M.MAV_RESULT_FAILED
        self._after = lambda: self.ep.request_message(peer, msg_id)
        return M.MAV_RESULT_ACCEPTED

    def _grant(self, cmd: Command, peer):
        if cmd.is_int:
            return M.MAV_RESULT_DENIED, "Lockstep: grant time with COMMAND_LONG"
        return self.lockstep.handle(cmd.params, peer, self._msg)

    def _capabilities(self, cmd: Command, peer):
        if cmd.p(1) != 1.0:
            return M.MAV_RESULT_ACCEPTED  # 0: "do not send", nothing to do
        self._after = lambda: self.ep.request_message(peer, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        return M.MAV_RESULT_ACCEPTED
