"""`xdrone why`: the counterfactual "why not X?" for one decision in a log."""

from __future__ import annotations

import argparse
from pathlib import Path

from protocol.errors import XdroneError
from xdrone.method_option import add_method_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `xdrone why`."""
    parser.add_argument("--log", type=Path, required=True, metavar="FILE", help="telemetry log (.tlog) holding decisions")
    parser.add_argument("--step", type=int, required=True, metavar="N", help="step number of the decision")
    parser.add_argument("--instead", required=True, metavar="ACTION", help="the move asked about: left, right, forward or backward")
    parser.add_argument("--episode", type=int, help="episode of the decision, when several have step N")
    parser.add_argument("--short", action="store_true", help="answer in the 50-character short form")
    add_method_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Answer with the probabilities as the station computed them at that step (history up to then)."""
    from introspection.sentences import percent
    from protocol.actions import ACTIONS, action_index
    from xdrone.commands.replay import load, require_decisions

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
