"""The vehicle's MAVLink endpoint: reads every link, routes, dispatches, streams telemetry.

``Endpoint.service()`` is called by the runner between physics steps. It

1. reads what has arrived on every link (never blocking), parses it per peer, drops what
   does not parse (garbage, bad CRC, unknown ids: counted in ``stats``) and, with a signing
   key, what is unsigned, badly signed or replayed (counted by kind, said once per link; see
   ``signing``), learns routes and forwards what is not for the vehicle alone (see ``router``);
2. dispatches what is for the vehicle to the command, position-target, mission, parameter,
   stream-rate and FTP handlers. A handler that raises is caught here: bad input is refused
   or ignored, never a crash of the vehicle;
3. sends due telemetry: each message is built once per service and packed per link.

Replies (COMMAND_ACK, mission and parameter answers, refusals) go to the peer that asked;
telemetry, the vehicle's own STATUSTEXT and PARAM_VALUE echoes of a set go to every peer.
Everything but telemetry (and what the router forwards) is queued per link ahead of telemetry
within the link's bandwidth budget (``pacing``, parameter SR_BUDGET_BPS): when a link is slow,
telemetry samples are skipped, never texts.
"""

from __future__ import annotations

import math
import select
import sys
import time
from typing import Callable

from autopilot.mavlink import ftp
from autopilot.mavlink.commands import CommandHandler
from autopilot.mavlink.dialect import mavlink as M
from autopilot.mavlink.links import Link, Peer, UdpInLink, UdpOutLink, all_fds
from autopilot.mavlink.mission_store import VehicleMissionStore
from autopilot.mavlink.mission_protocol import MissionProtocol
from autopilot.mavlink.pacing import LinkPacer
from autopilot.mavlink.param_protocol import ParamProtocol
from autopilot.mavlink.router import Router
from autopilot.mavlink.signing import VehicleSigning
from autopilot.mavlink.statustext import StatustextChunker
from autopilot.mavlink.streams import WALL_CAP_HZ, StreamSchedule
from autopilot.mavlink.targets import handle_position_target
from autopilot.mavlink.telemetry_messages import FIRMWARE_VERSION, Telemetry
from protocol.signing import rejection_kind

IGNORED_TYPES = frozenset({"BAD_DATA", "UNKNOWN"})


class Endpoint:
    """Makes one Vehicle (autopilot/vehicle.py) available on a set of MAVLink links."""

    def __init__(self, vehicle, links: list[Link], wall_cap_hz: float = WALL_CAP_HZ,
                 system: int = 1, component: int = 1, clock: Callable[[], float] = time.monotonic,
                 signing: VehicleSigning | None = None) -> None:
        self.vehicle = vehicle
        self.links = links
        self.signing = signing or VehicleSigning()  # without a key it still accepts a SETUP_SIGNING
        self.signing.attach(links)
        self.system = system
        self.component = component
        self.clock = clock
        self.stats = {"received": 0, "dropped": 0, "handler_errors": 0, "sent": 0, "skipped": 0}
        budget = self._budget if wall_cap_hz and wall_cap_hz > 0 else (lambda: 0.0)  # 0: no wall-clock limit
        self.pacers: dict[Link, LinkPacer] = {link: LinkPacer(link, budget, clock, self.stats) for link in links}
        self._pacer_list = list(self.pacers.values())  # service() looks at every one, every control period
        self.router = Router(links, system, self.pacers)
        self.schedules: dict[Link, StreamSchedule] = {link: StreamSchedule(wall_cap_hz=wall_cap_hz) for link in links}
        self._schedule_list = list(self.schedules.items())
        self.chunker = StatustextChunker()
        self.telemetry = Telemetry(vehicle)
        self.params = ParamProtocol(vehicle.params, self.send, self.statustext)
        self.missions = MissionProtocol(VehicleMissionStore(vehicle), self.send, self.statustext, clock=clock)
        self.commands = CommandHandler(self)
        self._reported_errors: set[str] = set()
        vehicle.on_statustext.connect(self._vehicle_text)
        vehicle.on_mission_item_reached.connect(self._item_reached)
        vehicle.on_mission_current.connect(self._mission_current)
        self._handlers: dict[str, Callable[[Peer, object], None]] = {
            "HEARTBEAT": self._heartbeat,
            "COMMAND_LONG": self.commands.handle_long,
            "COMMAND_INT": self.commands.handle_int,
            "SET_MODE": self.commands.handle_set_mode,
            "SET_POSITION_TARGET_LOCAL_NED": self._target,
            "SET_POSITION_TARGET_GLOBAL_INT": self._target,
            "REQUEST_DATA_STREAM": self._request_data_stream,
            "FILE_TRANSFER_PROTOCOL": self._ftp,
            "TIMESYNC": self._timesync,
            "SETUP_SIGNING": self._setup_signing,
        }
        for name in MissionProtocol._handlers:
            self._handlers[name] = self.missions.handle
        for name in ("PARAM_REQUEST_READ", "PARAM_SET"):
            self._handlers[name] = self.params.handle
        self._handlers["PARAM_REQUEST_LIST"] = self._param_list
        self._echo_pending = False
        self._echo_at = 0.0
        self._greeted: set[tuple[Peer, int, int]] = set()
        self._setup_poller()

    # ------------------------------------------------------------ sending
    def send(self, msg, peer: Peer | None = None) -> None:
        """Send one of the vehicle's messages to `peer`, or to every peer of every link."""
        if peer is not None:
            if peer in peer.link.peers:
                self.pacers[peer.link].push(peer.link.pack(msg), to=peer)
                self.stats["sent"] += 1
            return
        for link in self.links:
            if link.peers:
                self.pacers[link].push(link.pack(msg))
                self.stats["sent"] += 1

    def _budget(self) -> float:
        """SR_BUDGET_BPS: each link's bytes per wall-clock second (0 = unlimited)."""
        try:
            return float(self.vehicle.params.get("SR_BUDGET_BPS"))
        except (KeyError, AttributeError, TypeError, ValueError):
            return 0.0

    def statustext(self, severity: int, text: str, peer: Peer | None = None) -> None:
        """Send a STATUSTEXT (chunked when longer than 50 characters)."""
        for msg in self.chunker.messages(severity, text):
            self.send(msg, peer)

    def _vehicle_text(self, severity: int, text: str) -> None:
        self.statustext(severity, text)

    def _item_reached(self, seq: int) -> None:
        self.send(M.MAVLink_mission_item_reached_message(seq))

    def _mission_current(self, seq: int) -> None:
        self.send(self.telemetry.mission_current())

    # ------------------------------------------------------------ the loop
    def fds(self) -> list:
        """Every socket to wait on while the runner is ahead of the wall clock."""
        return all_fds(self.links)

    def _setup_poller(self) -> None:
        """One poll() over the UDP sockets instead of a failing recvfrom per link per service:
        the receive check is most of what a service costs at --speedup max when nothing arrives."""
        self._poller = select.poll()
        self._fd_link: dict[int, Link] = {}
        self._always: list[Link] = []
        for link in self.links:
            if isinstance(link, (UdpInLink, UdpOutLink)):
                for sock in link.fds():
                    self._poller.register(sock, select.POLLIN | select.POLLERR)
                    self._fd_link[sock.fileno()] = link
            else:  # TCP and mavutil links change their sockets: ask them every time
                self._always.append(link)

    def echo_target(self) -> None:
        """Send POSITION_TARGET_LOCAL_NED once the mode has taken the new target (at its next control step)."""
        v = self.vehicle
        period = getattr(v, "ctrl_dt", 0.0)
        now = v.time_s
        # the first control step after now (one at now itself has already run): a service between the two, as
        # when a packet wakes the runner mid-period, would still see the previous setpoint
        self._echo_at = (math.floor(now / period + 1e-6) + 1) * period - 1e-9 if period > 0 else now
        self._echo_pending = True

    def service(self) -> None:
        """Read and handle what has arrived, run the protocols' timers, send due telemetry."""
        if self._echo_pending and self.vehicle.time_s >= self._echo_at:
            self._echo_pending = False
            msg = self.telemetry.position_target_local_ned()
            if msg is not None:
                self.send(msg)
        for pacer in self._pacer_list:
            if pacer.queue:
                pacer.flush()
        if self._fd_link:
            for fd, _event in self._poller.poll(0):
                self._read(self._fd_link[fd])
        for link in self._always:
            self._read(link)
        self.params.service()
        self.missions.service()
        self._stream()

    def _read(self, link: Link) -> None:
        for peer, data in link.poll():
            for msg in peer.parse(data):
                self._receive(peer, msg)

    def _receive(self, peer: Peer, msg) -> None:
        self.stats["received"] += 1
        kind = msg.get_type()
        if kind in IGNORED_TYPES:
            self.stats["dropped"] += 1
            if kind == "BAD_DATA" and self.signing.enabled:
                rejected = rejection_kind(msg)
                if rejected is not None:
                    self._rejected(peer, rejected)
            return
        if msg.get_srcSystem() == self.system and msg.get_srcComponent() == self.component:
            self.stats["dropped"] += 1
            return  # our own message come back (a loop in the network): never route it again
        router = self.router
        router.learn(peer, msg)
        router.forward(peer, msg)
        if not router.for_us(msg):
            return
        target_comp = getattr(msg, "target_component", 0)
        if target_comp not in (0, self.component) and kind != "HEARTBEAT":
            return  # for another component of system 1 (a camera, a gimbal): we have none
        handler = self._handlers.get(kind)
        if handler is None:
            return
        try:
            handler(peer, msg)
        except Exception as exc:  # bad input must never stop the vehicle
            self.stats["handler_errors"] += 1
            self._report(f"ignored {kind} that could not be handled", exc)

    def _rejected(self, peer: Peer, kind: str) -> None:
        """A message the signing check refused: counted; the first on each link is said to everyone."""
        link = peer.link
        if self.signing.rejected(link, kind):
            n = self.links.index(link) + 1  # one STATUSTEXT (<= 50 characters): "link N" is the Nth --link
            self.statustext(M.MAV_SEVERITY_WARNING, f"Signing: rejected {kind} message on link {n}")
            print(f"xdrone vehicle: signing: rejecting {kind} messages on link {n} ({link.describe()}); "
                  "counted, said once per link", file=sys.stderr, flush=True)

    def _setup_signing(self, peer: Peer, msg) -> None:
        """SETUP_SIGNING: over any link while there is no key, only signed once there is (the parser's check)."""
        self.statustext(M.MAV_SEVERITY_NOTICE, self.signing.setup(msg))

    def _report(self, what: str, exc: Exception) -> None:
        """One stderr line per kind of failure (not one per packet)."""
        key = f"{what}:{type(exc).__name__}"
        if key not in self._reported_errors:
            self._reported_errors.add(key)
            print(f"xdrone vehicle: {what}: {exc!r}", file=sys.stderr)

    def _stream(self) -> None:
        sim = self.vehicle.time_s
        wall = self.clock()
        built: dict[int, object] = {}
        for link, schedule in self._schedule_list:
            if not link.peers:
                continue
            for msg_id in schedule.due(sim, wall):
                msg = built.get(msg_id, False)
                if msg is False:
                    try:
                        msg = self.telemetry.build(msg_id)
                    except (ValueError, OverflowError, TypeError) as exc:  # e.g. a NaN where an int goes
                        msg = None
                        self._report(f"telemetry {msg_id}", exc)
                    built[msg_id] = msg
                if msg is not None:
                    buf = link.pack(msg)
                    if self.pacers[link].telemetry_ok(len(buf)):
                        link.send_all(buf)
                        self.stats["sent"] += 1
                    else:  # over budget or texts waiting: this sample is skipped, and its number unused
                        link.encoder.seq = (link.encoder.seq - 1) & 0xFF
                        self.stats["skipped"] += 1

    # ------------------------------------------------------------ handlers
    def _heartbeat(self, peer: Peer, msg) -> None:
        if msg.type == M.MAV_TYPE_GCS:
            self.vehicle.gcs_heartbeat(self.clock())
            self._greet(peer, msg)

    def _param_list(self, peer: Peer, msg) -> None:
        """PARAM_REQUEST_LIST: the banner and AUTOPILOT_VERSION first, then the parameters.

        ArduPilot sends its banner here ("requesting parameters is a convenient way to get extra
        information"); the version goes with it because DroneKit asks for AUTOPILOT_VERSION only
        at the vehicle's second heartbeat, and with 52 parameters (not ArduCopter's 900) its
        connect() can return before that: `vehicle.version` read "APM:Copter-None.None.None".
        """
        self.statustext(M.MAV_SEVERITY_INFO, "ArduCopter V{}.{}.{} (xdrone)".format(*FIRMWARE_VERSION), peer)
        self.request_message(peer, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        self.params.handle(peer, msg)

    def _greet(self, peer: Peer, msg) -> None:
        """AUTOPILOT_VERSION to a ground station at its first heartbeat, unasked (see `_param_list`)."""
        key = (peer, msg.get_srcSystem(), msg.get_srcComponent())
        if key in self._greeted:
            return
        if len(self._greeted) > 256:  # peers come and go on a udpin link: forget the old ones
            self._greeted.clear()
        self._greeted.add(key)
        self.request_message(peer, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)

    def _target(self, peer: Peer, msg) -> None:
        handle_position_target(self, peer, msg)

    def _request_data_stream(self, peer: Peer, msg) -> None:
        self.schedules[peer.link].request_data_stream(msg.req_stream_id, float(msg.req_message_rate),
                                                      msg.start_stop == 1)

    def _ftp(self, peer: Peer, msg) -> None:
        reply = ftp.reply(msg)
        if reply is not None:
            self.send(reply, peer)

    def _timesync(self, peer: Peer, msg) -> None:
        if msg.tc1 == 0:  # a request: answer with our (simulation) time, as ArduPilot does
            self.send(M.MAVLink_timesync_message(int(self.vehicle.time_s * 1e9), msg.ts1), peer)

    def request_message(self, peer: Peer, msg_id: int) -> bool:
        """Send one message now (REQUEST_MESSAGE); False when the vehicle cannot produce it."""
        msg = self.telemetry.build(msg_id)
        if msg is None:
            return False
        self.send(msg, peer)
        return True

    def close(self) -> None:
        """Close every link and stop listening to the vehicle."""
        v = self.vehicle
        v.on_statustext.disconnect(self._vehicle_text)
        v.on_mission_item_reached.disconnect(self._item_reached)
        v.on_mission_current.disconnect(self._mission_current)
        for link in self.links:
            link.close()
