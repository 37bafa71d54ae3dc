"""`xdrone why`: the counterfactual "why not X?" for one decision in a log."""

from __future__ import annotations

import argparse
from pathlib import Path

from protocol.errors import XdroneError
from xdrone.method_option import add_method_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `xdrone why`."""
    parser.add_argument("log", type=Path, nargs="?", metavar="FILE.tlog", help="telemetry log holding decisions (required, here or as --log)")
    parser.add_argument("--log", type=Path, dest="log_option", metavar="FILE.tlog",
                        help="the same log, as an option (default: the positional FILE.tlog)")
    parser.add_argument("--step", type=int, required=True, metavar="N",
                        help="step number of the decision, as the station and replay number it: from 0 "
                             "(docs/steps.md; required)")
    parser.add_argument("--instead", required=True, metavar="ACTION",
                        help="the move asked about: left, right, forward or backward (required)")
    parser.add_argument("--episode", type=int, metavar="N",
                        help="episode of the decision, when several have step N (default: the only one)")
    parser.add_argument("--short", action="store_true", help="answer in the 50-character short form (default: sentence)")
    add_method_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Answer with the probabilities as the station computed them at that step (history up to then)."""
    from introspection.sentences import percent
    from protocol.actions import ACTIONS, action_index
    from xdrone.commands.replay import load, require_decisions

    if args.log is not None and args.log_option is not None and args.log != args.log_option:
        raise XdroneError(f"two logs given ({args.log} and --log {args.log_option}); give one")
    args.log = args.log or args.log_option
    if args.log is None:
        raise XdroneError("no log given: xdrone why FILE.tlog --step N --instead ACTION")
    try:
        instead = action_index(args.instead)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    result = load(args.log, args.method)
    require_decisions(result)
    matches = [e for e in result.explanations
               if e.decision.step == args.step and (args.episode is None or e.decision.episode == args.episode)]
    if not matches:
        steps = sorted({e.decision.step for e in result.explanations})
        where = f" of episode {args.episode}" if args.episode is not None else ""
        raise XdroneError(f"no decision at step {args.step}{where} in {args.log} (steps {steps[0]}..{steps[-1]})")
    episodes = sorted({e.decision.episode for e in matches})
    if len(episodes) > 1:
        raise XdroneError(f"step {args.step} occurs in episodes {episodes}; choose one with --episode")
    e = matches[-1]
    if e.decision.action == instead:
        p = percent(e.probabilities[instead])
        raise XdroneError(f"at step {args.step} the agent did move {ACTIONS[instead]} ({p} %); ask about another move")
    short, long = e.why_not(instead)
    print(short if args.short else f"Step {args.step}, why not {ACTIONS[instead]}? {long}.")
    return 0
