"""`xdrone review`: a flight review page (one offline HTML file) for a .tlog, and its path as KML."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from protocol.errors import XdroneError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `xdrone review`."""
    parser.add_argument("log", type=Path, metavar="TLOG", help="telemetry log (an xdrone mission's session.tlog, "
                                                              "or any ArduPilot / PX4 tlog)")
    parser.add_argument("--out", type=Path, required=True, metavar="PAGE.html",
                        help="the page to write (self-contained: opens offline in any browser; required)")
    parser.add_argument("--kml", type=Path, metavar="PATH.kml", help="also write the flown path for Google Earth")


def check_log(path: Path) -> None:
    """XdroneError for a path that is no readable log file."""
    if path.is_dir():
        raise XdroneError(f"{path} is a folder, not a log file: give a .tlog file")
    if not path.is_file():
        raise XdroneError(f"{path}: no such log file")
    if path.stat().st_size == 0:
        raise XdroneError(f"{path}: the log is empty")


def run(args: argparse.Namespace) -> int:
    """Write the page (and the KML); print what was written, the decisions and any skipped bytes."""
    check_log(args.log)
    if args.out.is_dir():
        raise XdroneError(f"--out {args.out} is a folder: give the page's file name, e.g. {args.out / 'review.html'}")
    from xdrone.review.build import check_readable, check_track
    from xdrone.review.data import read_review
    from xdrone.review.kml import write_kml
    from xdrone.review.page import write_page

    start = time.monotonic()
    try:
        review = read_review(args.log)
    except OSError as exc:
        raise XdroneError(f"{args.log}: cannot read: {exc.strerror or exc}") from None
    rep = review.replay
    try:
        check_readable(review)
        if args.kml is not None:
            check_track(review)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    try:
        page = write_page(review, args.out)
        kml = write_kml(review, args.kml) if args.kml is not None else None
    except OSError as exc:
        raise XdroneError(f"cannot write {exc.filename or args.out}: {exc.strerror or exc}") from None
    what = f"{len(review.steps)} decisions" if review.steps else "no agent decisions (telemetry only)"
    damage = f"; skipped {rep.bad_bytes} bad bytes in {rep.bad_packets} packets" if rep.bad_bytes else ""
    if review.mismatched:  # whole packets of a message this reader defines otherwise: not damage
        ids = ", ".join(f"{n} of message id {k}" for k, n in sorted(review.mismatched.items()))
        damage = f"; skipped {rep.bad_bytes} bytes of packets this reader defines otherwise ({ids})"
    print(f"review: {what} from {rep.messages} messages{damage}; {page.stat().st_size // 1024} KiB page in "
          f"{time.monotonic() - start:.1f} s", file=sys.stderr)
    print(f"review: wrote {page}", file=sys.stderr)
    if kml is not None:
        print(f"review: wrote {kml}", file=sys.stderr)
    return 0
