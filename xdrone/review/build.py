"""`write_review`: the one call that turns a tlog into its review page (and KML), for `xdrone review` and missions."""

from __future__ import annotations

from pathlib import Path

from xdrone.review.data import Review, read_review
from xdrone.review.kml import write_kml
from xdrone.review.page import write_page

FEW_MESSAGES = 10
"""A file with fewer messages than this that are also under half its bytes is no log: random bytes match the odd
packet (a damaged log keeps most of its messages, a short clean log most of its bytes)."""


def check_readable(review: Review) -> None:
    """ValueError when the file is no telemetry log at all."""
    rep = review.replay
    if not rep.messages or (rep.messages < FEW_MESSAGES and rep.good_bytes < 0.5 * rep.size):
        raise ValueError(f"{rep.path}: not a telemetry log: {rep.good_bytes} of its {rep.size} bytes read as MAVLink "
                         f"({rep.messages} messages)")


def check_track(review: Review) -> None:
    """ValueError when the log has no GPS position to write as KML."""
    if not review.track:
        raise ValueError(f"{review.path}: no GPS positions (GLOBAL_POSITION_INT) in this log to write as KML")


def write_review(tlog: Path, out_html: Path, kml: Path | None = None) -> Path:
    """Write the review page of `tlog` to `out_html` (and its path as KML); the page's path.

    OSError when the log cannot be read or an output cannot be written; ValueError when the file is no
    telemetry log, or KML is asked for a log without GPS positions (the page is written first).
    """
    review = read_review(Path(tlog))
    check_readable(review)
    page = write_page(review, Path(out_html))
    if kml is not None:
        check_track(review)
        write_kml(review, Path(kml))
    return page
