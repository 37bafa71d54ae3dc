"""`xdrone replay`: regenerate the ground station's explanations offline from a .tlog."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from protocol.errors import XdroneError
from xdrone.method_option import add_method_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `xdrone replay`."""
    parser.add_argument("log", type=Path, metavar="FILE.tlog", help="telemetry log (MAVProxy / xdrone station format)")
    parser.add_argument("--csv", type=Path, metavar="OUT",
                        help="write one row per decision to this CSV file (default: none; docs/python.md explains "
                             "its columns)")
    parser.add_argument("--json", type=Path, metavar="OUT",
                        help="write the summary, decisions and texts to this JSON file (default: none)")
    parser.add_argument("--force", action="store_true",
                        help="let --csv / --json overwrite an existing file (default: refuse)")
    parser.add_argument("--short", action="store_true",
                        help="print the 50-character short forms instead of the sentences (default: sentences)")
    parser.add_argument("--texts", action="store_true",
                        help="also print every (reassembled) STATUSTEXT found in the log (default off)")
    add_method_argument(parser)


def load(path: Path, method: str | None = None):
    """Replay a log with a success estimator, turning unreadable files into one-line errors."""
    from introspection.estimators import DEFAULT
    from introspection.explainer import Explainer
    from introspection.replay import replay_log

    if path.is_dir():
        inside = sorted(path.glob("*.tlog")) or sorted(path.glob("*/*.tlog"))
        hint = f", e.g. {inside[0]}" if inside else ""
        raise XdroneError(f"{path} is a folder, not a log file: give a .tlog file{hint}")
    if not path.is_file():
        raise XdroneError(f"{path}: no such log file")
    try:
        return replay_log(path, Explainer(method=method or DEFAULT))
    except OSError as exc:
        raise XdroneError(f"{path}: cannot read: {exc.strerror or exc}") from None


def describe_damage(result) -> str:
    """' (N bad bytes skipped)' when the log was damaged, else ''."""
    return f"; skipped {result.bad_bytes} bad bytes" if result.bad_bytes else ""


def require_decisions(result) -> None:
    """XdroneError when a log holds no decisions (e.g. from another vehicle)."""
    if not result.explanations:
        what = f"{result.messages} messages" + describe_damage(result)
        raise XdroneError(f"{result.path}: no agent decisions (DEBUG_FLOAT_ARRAY \"xrl\") in this log ({what})")


def check_output(path: Path | None, option: str, log: Path, force: bool, other: Path | None = None) -> None:
    """Refuse an output that is the log being read, the other output, an existing file without --force, or one
    whose folder does not exist: one line, before anything is read or written."""
    if path is None:
        return
    if path.exists() and log.exists() and path.resolve() == log.resolve():
        raise XdroneError(f"{option} {path} is the log being read; give another file")
    if other is not None and path.resolve() == other.resolve():
        raise XdroneError(f"{option} {path} is also the other output; give two different files")
    if path.is_dir():
        raise XdroneError(f"{option} {path} is a folder; give a file name")
    if path.exists() and not force:
        raise XdroneError(f"{option} {path} already exists; use --force to overwrite it")
    if not path.parent.is_dir():
        raise XdroneError(f"{option} {path}: the folder {path.parent} does not exist")


def run(args: argparse.Namespace) -> int:
    """Print the regenerated explanations; write CSV/JSON; report bad bytes and the match with the live texts."""
    from introspection.replay import write_csv, write_json

    check_output(args.csv, "--csv", args.log, args.force)
    check_output(args.json, "--json", args.log, args.force, args.csv)
    result = load(args.log, args.method)
    require_decisions(result)
    for e in result.explanations:
        print(e.short if args.short else e.long)
    if args.texts:
        for t in result.texts:
            print(f"STATUSTEXT {t.sysid}/{t.compid}: {t.text}" + ("" if t.complete else " [incomplete]"))
    written = []
    try:
        if args.csv:
            written.append(write_csv(result, args.csv))
        if args.json:
            written.append(write_json(result, args.json))
    except OSError as exc:
        raise XdroneError(f"cannot write {exc.filename}: {exc.strerror}") from None
    live = result.live_match()
    verdict = {None: "no live station texts in the log",
               True: f"identical to the {len(result.station_texts())} live station texts in the log",
               False: f"DIFFERENT from the live station texts in the log from text {result.first_difference()} on "
                      "(a log that starts after the station did, or lost packets, gives the replay another history)"}[live]
    print(f"replay: {len(result.explanations)} decisions from {result.messages} messages"
          f"{describe_damage(result)}; {verdict}", file=sys.stderr)
    flagged = sum(e.flagged for e in result.explanations)
    shown = ", ".join(sorted({e.method for e in result.explanations}))
    print(f"replay: method {shown}; flagged (another move clearly better by the estimate itself): {flagged} of "
          f"{len(result.explanations)} decisions", file=sys.stderr)
    for w in result.invalid_decisions:
        print(f"replay: ignored a bad decision from {w}", file=sys.stderr)
    for path in written:
        print(f"replay: wrote {path}", file=sys.stderr)
    return 1 if live is False else 0
