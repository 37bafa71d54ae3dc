"""`xdrone fly`: a trained agent flies the mailbox search through any ArduCopter-compatible vehicle."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from protocol.errors import XdroneError
from protocol.signing import add_signing_argument, signing_key
from xdrone.help_text import note_default

DEFAULT_CONNECT = "udpout:127.0.0.1:14540"
"""The pilot's link of `xdrone vehicle`'s defaults (14550 is left to QGroundControl)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone fly`."""
    p.add_argument("--model", required=True, metavar="PATH", help="trained model (model.zip or its folder; required)")
    p.add_argument("--connect", "--link", dest="connect", default=DEFAULT_CONNECT, metavar="CONN",
                   help=f"pymavlink connection string of the vehicle (default {DEFAULT_CONNECT}, the pilot's link "
                        "of `xdrone vehicle`)")
    p.add_argument("--task", default=None, help="episodic or non-episodic (default: the model's)")
    p.add_argument("--episodes", type=int, default=1, metavar="N", help="episodic: episodes to fly (default 1)")
    p.add_argument("--steps", type=int, default=None, metavar="N", help="stop after this many steps (default: no limit)")
    p.add_argument("--finds", type=int, default=None, metavar="N",
                   help="non-episodic: stop after this many finds (default: no limit)")
    p.add_argument("--step-budget", type=int, default=None, metavar="N",
                   help="the search ends after this many steps, and the estimates judge success within what is left "
                        "of them (default: no budget)")
    p.add_argument("--altitude", type=float, default=5.0, metavar="M", help="search height in metres (default 5)")
    p.add_argument("--tolerance", type=float, default=0.1, metavar="M", help="arrival tolerance in metres (default 0.1)")
    p.add_argument("--settle", type=float, default=0.3, metavar="S",
                   help="simulated seconds the drone must stay within tolerance to have arrived (default 0.3)")
    p.add_argument("--move-timeout", type=float, default=15.0, metavar="S",
                   help="simulated seconds allowed per move (default 15)")
    p.add_argument("--start", default=None, metavar="X,Y", help="start cell 'x,y' (default: random from --seed)")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="start cells and the estimates' random draws (default 0)")
    p.add_argument("--no-land", action="store_true", help="stay in the air at the end (default: land)")
    p.add_argument("--log", type=Path, default=None, metavar="FILE", help="write the flight log (JSON) here (default: none)")
    p.add_argument("--no-estimates", action="store_true",
                   help="send decisions without the carried success estimates (the station then shows the paper's "
                        "method; default: send them)")
    p.add_argument("--wall-timeout", type=float, default=30.0, metavar="S",
                   help="give up on a silent vehicle after this many wall-clock seconds (default 30)")
    p.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=True,
                   help="hold the vehicle's simulated time while the agent decides, so a seeded flight repeats "
                        "exactly (default on; a vehicle that cannot, such as ArduPilot SITL, is flown free-running)")
    add_signing_argument(p)
    note_default(p, "--signing", "none: unsigned")


def parse_cell(text: str | None, cells: int = 40) -> tuple[int, int] | None:
    """'x,y' -> (x, y) within the square, or None."""
    if text is None:
        return None
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError:
        raise XdroneError(f"--start must be 'x,y' cell indices, got {text!r}") from None
    if not (0 <= x < cells and 0 <= y < cells):
        raise XdroneError(f"--start cell ({x}, {y}) lies outside the square (0..{cells - 1})")
    return x, y


def run(args: argparse.Namespace) -> int:
    """Fly and print each step and the outcome."""
    from learner.flight.backend import FlightSettings
    from learner.dqn.model_io import load_agent
    from learner.flight.pilot import FlightGoal, fly
    from mavclient.vehicle_link import ArrivalSettings
    from protocol.actions import ACTIONS

    for name in ("episodes", "steps", "finds", "step_budget"):
        v = getattr(args, name)
        if v is not None and v < 1:
            raise XdroneError(f"--{name.replace('_', '-')} must be at least 1, got {v}")
    if not (0.5 <= args.altitude <= 100):
        raise XdroneError(f"--altitude must be between 0.5 and 100 m, got {args.altitude}")
    if not (0 < args.tolerance < 0.5):
        raise XdroneError(f"--tolerance must be in (0, 0.5) m, got {args.tolerance}")
    start = parse_cell(args.start)
    key = signing_key(args)
    agent = load_agent(args.model, args.task)
    settings = FlightSettings(args.altitude, ArrivalSettings(args.tolerance, args.settle, timeout_s=args.move_timeout), start)
    goal = FlightGoal(args.episodes, args.steps, args.finds, land=not args.no_land, step_budget=args.step_budget)

    def show(rec) -> None:
        # the decision's step number, as the station, replay and `why` number it (docs/steps.md)
        tag = " REFUSED" if rec.refused else (" FOUND" if rec.found else "")
        print(f"step {rec.decision.step:3d}: {ACTIONS[rec.action]:<8} to ({rec.north:5.1f}, {rec.east:5.1f}) "
              f"range {rec.range_m:5.1f} m reward {rec.reward:+7.1f}{tag}", flush=True)

    print(f"flying {agent.path} ({agent.task}, {agent.obs_mode} observation) via {args.connect}")
    source = None
    if not args.no_estimates:
        from flightsim.world import WorldConfig
        from learner.estimates.decision_estimates import EstimateSource

        source = EstimateSource.for_model(agent.model, agent.path.parent, agent.obs_mode,
                                          WorldConfig(respawn=agent.task == "non-episodic"), args.seed)
    from learner.flight.pilot import FlightLog

    log = FlightLog(agent.task, agent.obs_mode)
    print(f"waiting for a heartbeat on {args.connect} (up to {args.wall_timeout:g} s) ...", flush=True)
    try:
        fly(agent.model, args.connect, agent.task, agent.obs_mode, goal, settings, args.seed,
            on_step=show, wall_timeout_s=args.wall_timeout, estimates=source, lockstep=args.lockstep,
            signing_key=key, log=log)
    except BaseException as exc:  # a lost link, a refusal, Ctrl-C: the steps flown so far are not thrown away
        if args.log:
            log.error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            log.ended_by = "error"
            log.save(args.log)
            print(f"partial log ({len(log.steps)} steps): {args.log}", file=sys.stderr, flush=True)
        raise
    if log.end_line:
        print(log.end_line, flush=True)  # the budget or the vehicle ended the search: one line that says so
    from introspection.sentences import plural

    print(f"{plural(len(log.steps), 'step')}, {plural(log.finds, 'find')}, "
          f"{plural(len(log.refusals), 'refused move')} (ended by {log.ended_by})")
    if args.log:
        log.save(args.log)
        print(f"log: {args.log}")
    return 0
