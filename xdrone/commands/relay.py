"""`xdrone relay`: a UDP relay between two MAVLink processes that injects link faults."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone relay`."""
    p.add_argument("--listen", required=True, metavar="udpin:HOST:PORT",
                   help="where clients send (e.g. a ground station's udpout), answers go back to the last sender (required)")
    p.add_argument("--connect", "--to", dest="to", required=True, metavar="udpout:HOST:PORT",
                   help="the vehicle side: where their datagrams go (e.g. a vehicle's udpin link; required)")
    p.add_argument("--loss", default="0", metavar="PCT", help="datagrams lost, percent per direction (default 0)")
    p.add_argument("--latency", default="0", metavar="T", help="delay per datagram, e.g. 100ms or 0.1s (a bare number is ms; default 0)")
    p.add_argument("--jitter", default="0", metavar="T", help="uniform jitter +- T on the delay (default 0; never reorders)")
    p.add_argument("--duplicate", default="0", metavar="PCT", help="datagrams delivered twice, percent (default 0)")
    p.add_argument("--reorder", default="0", metavar="PCT",
                   help="datagrams held back until the next one has passed, percent (default 0)")
    p.add_argument("--corrupt", default="0", metavar="PCT", help="datagrams with 1-3 random bytes flipped, percent (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault pattern (default 0)")
    p.add_argument("--stats", type=Path, default=None, metavar="FILE", help="write the counts as JSON here at exit (default: none)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S wall-clock seconds (default: run until stopped)")


def faults_from_args(args: argparse.Namespace):
    """The FaultConfig of the command line (XdroneError naming the bad option)."""
    from linkfaults.model import FaultConfig, parse_duration, parse_percent

    return FaultConfig(loss=parse_percent(args.loss, "--loss"), latency_s=parse_duration(args.latency, "--latency"),
                       jitter_s=parse_duration(args.jitter, "--jitter"),
                       duplicate=parse_percent(args.duplicate, "--duplicate"),
                       reorder=parse_percent(args.reorder, "--reorder"), corrupt=parse_percent(args.corrupt, "--corrupt"),
                       seed=args.seed)


def print_counts(stats: dict, stream=sys.stdout) -> None:
    """One line per direction: in, dropped, duplicated, reordered, corrupted, out."""
    for direction, c in stats["directions"].items():
        print(f"xdrone relay: {direction:7s} in {c['in']}, dropped {c['dropped']}, duplicated {c['duplicated']}, "
              f"reordered {c['reordered']}, corrupted {c['corrupted']}, out {c['out']}", file=stream, flush=True)


def run(args: argparse.Namespace) -> int:
    """Relay until SIGINT, SIGTERM or --duration; print the counts (and write --stats)."""
    from protocol.errors import XdroneError
    from protocol.stop_flag import StopFlag, restore_handlers
    from linkfaults.engine import Relay, parse_endpoint

    faults = faults_from_args(args)
    listen = parse_endpoint(args.listen, "udpin:", "--listen")
    to = parse_endpoint(args.to, "udpout:", "--connect/--to")
    if args.duration is not None and not args.duration > 0:
        raise XdroneError(f"--duration must be a positive number of seconds, got {args.duration:g}")
    stop = StopFlag()
    old = stop.on_signals(signal.SIGTERM, signal.SIGHUP, signal.SIGINT)
    relay = Relay(listen, to, faults).start()
    try:
        print(f"xdrone relay: ready, udpin:{relay.listen[0]}:{relay.port} <-> {args.to} ({faults.describe()})",
              flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not stop.requested:
            time.sleep(0.2)
            if deadline is not None and time.monotonic() >= deadline:
                break
    finally:
        stats = relay.stop()
        restore_handlers(old)
    print_counts(stats)
    if args.stats is not None:
        args.stats.parent.mkdir(parents=True, exist_ok=True)
        import json

        args.stats.write_text(json.dumps(stats, indent=2))
        print(f"xdrone relay: stats written to {args.stats}", flush=True)
    return 0
