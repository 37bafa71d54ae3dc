"""`xdrone station`: listen to the MAVLink network and explain every decision as STATUSTEXT."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from protocol.errors import XdroneError
from protocol.stop_flag import StopFlag
from protocol.signing import REJECTED, add_signing_argument, apply_signing, signing_key

DEFAULT_CONNECT = "udpin:127.0.0.1:14550"
"""This machine only, as the vehicle: listening beyond it is the operator's explicit choice."""


def default_tlog() -> Path:
    """runs/station-<UTC time>/session.tlog"""
    return Path("runs") / time.strftime("station-%Y%m%d-%H%M%S", time.gmtime()) / "session.tlog"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `xdrone station`."""
    from protocol.mavlink import STATION_COMPID, STATION_SYSID
    from xdrone.method_option import add_method_argument

    add_method_argument(parser)

    parser.add_argument("--connect", action="append", metavar="CONN",
                        help="pymavlink connection string (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                             "or a file); repeat to serve several links (default udpin:127.0.0.1:14550, this machine only)")
    parser.add_argument("--tlog", type=Path, help="telemetry log to write (default runs/station-<time>/session.tlog)")
    parser.add_argument("--no-console", action="store_true",
                        help="headless: print one line per explanation instead of the terminal view "
                             "(the view also answers typed questions such as 'why 12 right')")
    parser.add_argument("--size", type=float, default=40.0, help="side of the search square in metres, for the view")
    parser.add_argument("--duration", type=float, help="stop after this many seconds (wall clock)")
    parser.add_argument("--max-decisions", type=int, help="stop after explaining this many decisions")
    parser.add_argument("--idle-timeout", type=float, help="stop when nothing was received for this many seconds")
    parser.add_argument("--sysid", type=int, default=STATION_SYSID,
                        help=f"our MAVLink system id (default {STATION_SYSID}; use the vehicle's, e.g. 1, for MAVSDK clients, "
                             "which show only texts from the vehicle's own system)")
    parser.add_argument("--compid", type=int, default=STATION_COMPID,
                        help=f"our MAVLink component id (default {STATION_COMPID})")
    add_signing_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run the ground station until stopped (Ctrl-C, SIGTERM, --duration, --max-decisions, --idle-timeout)."""
    from introspection.tlog import TlogWriter
    from protocol.mavlink import check_connection_string, connect, listens_beyond_machine, mavutil

    conns_spec = args.connect or [DEFAULT_CONNECT]
    for spec in conns_spec:
        try:
            check_connection_string(spec)
        except ValueError as exc:
            raise XdroneError(str(exc)) from None
    for name in ("duration", "idle_timeout"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise XdroneError(f"--{name.replace('_', '-')} must be a positive number of seconds")
    if args.max_decisions is not None and args.max_decisions < 1:
        raise XdroneError("--max-decisions must be at least 1")
    if not args.size > 0:
        raise XdroneError("--size must be a positive number of metres")
    if not (1 <= args.sysid <= 255 and 1 <= args.compid <= 255):
        raise XdroneError("--sysid and --compid must lie in 1..255")
    key = signing_key(args)
    exposed = [spec for spec in conns_spec if listens_beyond_machine(spec)]
    if exposed and key is None:
        # Anyone who can reach the port can feed the operator decisions to explain.
        print(f"xdrone station: warning: open to the network without MAVLink signing on {', '.join(exposed)}: "
              "any machine that reaches it can send decisions to explain; use --signing", file=sys.stderr)

    conns = []
    try:
        for spec in conns_spec:
            try:
                conns.append(connect(spec, args.sysid, args.compid))
            except Exception as exc:  # pymavlink raises OSError, ValueError, serial errors ...
                raise XdroneError(f"cannot open {spec}: {exc}") from None
            if not isinstance(conns[-1], mavutil.mavlogfile):  # a log is read as recorded: its stamps are old
                apply_signing(conns[-1], key, link_id=len(conns) - 1)
        tlog_path = args.tlog or default_tlog()
        try:
            tlog = TlogWriter(tlog_path)
        except OSError as exc:
            raise XdroneError(f"cannot write the tlog {tlog_path}: {exc.strerror or exc}") from None
        stop = StopFlag()
        stop.on_signals(signal.SIGTERM)  # SIGTERM from a mission runner: close the log cleanly
        print(f"station: listening on {', '.join(conns_spec)}; recording {tlog_path}", file=sys.stderr, flush=True)
        print(f"station: waiting for a heartbeat on {', '.join(conns_spec)} ...", file=sys.stderr, flush=True)
        with tlog:
            reason, station = _serve(args, conns, tlog, lambda: stop.requested)
        rejected = ""
        if key is not None:
            rejected = "; signing rejected " + ", ".join(f"{station.rejected[k]} {k}" for k in REJECTED)
        print(f"station: {reason}; explained {station.decisions} decisions "
              f"({station.bad_decisions} bad, {station.seen.repeats} duplicates ignored) from {station.messages} messages"
              f"{rejected}", file=sys.stderr)
        print(f"station: tlog {tlog_path}", flush=True)
        return 0
    finally:
        for conn in conns:
            try:
                conn.close()
            except Exception:
                pass


def _serve(args, conns, tlog, should_stop):
    """Run the station with or without the console; return (why it stopped, the station)."""
    from introspection.console import ConsoleView
    from introspection.explainer import Explainer
    from introspection.station import Station

    kwargs = dict(duration=args.duration, max_decisions=args.max_decisions, idle_timeout=args.idle_timeout)
    if args.no_console:
        station = Station(conns, tlog, explainer=Explainer(method=args.method),
                          on_explanation=lambda e: print(e.long, flush=True), on_message=_first_heartbeat(),
                          sysid=args.sysid, compid=args.compid)
        try:
            reason = station.run(should_stop, **kwargs)
        except KeyboardInterrupt:
            reason = "interrupted"
    else:
        from rich.live import Live

        from introspection.typed_input import TypedLines

        view = ConsoleView(size=args.size)
        view.waiting_on = ", ".join(args.connect or [DEFAULT_CONNECT])
        station = Station(conns, tlog, explainer=Explainer(method=args.method), on_message=view.observe,
                          on_explanation=view.add_explanation,
                          on_warning=lambda text: view.texts.append(f"! {text}"), sysid=args.sysid, compid=args.compid)
        last = [0.0]
        # The alternate screen, redrawn whole: nothing the view draws scrolls into the terminal's history.
        with TypedLines() as keys, Live(view.render(), auto_refresh=False, transient=True, screen=True) as live:
            def frame():
                size = live.console.size
                view.typing = keys.typing if keys.active else None
                return view.render(width=size.width, height=size.height)

            def tick() -> None:
                while not keys.lines.empty():
                    question = keys.lines.get()
                    view.texts.append(f"? {question.strip()}: {view.answer(question)}")
                    last[0] = 0.0  # show the answer at once
                now = time.monotonic()
                if now - last[0] >= 0.1:  # 10 Hz is plenty for a human and keeps the loop responsive
                    last[0] = now
                    live.update(frame(), refresh=True)
            try:
                reason = station.run(should_stop, on_tick=tick, **kwargs)
            except KeyboardInterrupt:
                reason = "interrupted"
            final = frame()
        live.console.print(final)  # the last view stays on the normal screen, once
    return reason, station


def _first_heartbeat():
    """An on_message hook that says once when the first vehicle heartbeat has come (the wait is over)."""
    from protocol.mavlink import mavlink

    heard: list[int] = []

    def on_message(msg) -> None:
        if not heard and msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            heard.append(msg.get_srcSystem())
            print(f"station: heartbeat from the vehicle (system {heard[0]})", file=sys.stderr, flush=True)
    return on_message
