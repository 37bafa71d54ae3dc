"""`xdrone evaluate --model M --flight N`: an agent judged by N missions flown through the whole stack."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from protocol.errors import XdroneError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone evaluate`."""
    p.add_argument("--model", required=True, help="trained model (model.zip or its folder)")
    p.add_argument("--flight", type=int, required=True, metavar="N",
                   help="missions to fly (vehicle, pilot and station as processes, --speedup max), each with a "
                        "random mailbox layout and start drawn from the seed")
    p.add_argument("--range-noise", type=float, default=0.0, metavar="M",
                   help="the vehicle's range-sensor noise, metres, 1 sigma (default 0: exact)")
    p.add_argument("--wind", default=None, metavar="S,G", help="mean wind S and gust G in m/s (default calm)")
    p.add_argument("--seed", type=int, default=0, help="seed of the layouts, starts, wind directions (default 0)")
    p.add_argument("--steps", type=int, default=None,
                   help="non-episodic: moves per mission (default 200); episodic missions fly one episode")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/evaluate-<model>-<time>)")
    p.add_argument("--estimates", action="store_true",
                   help="the decisions carry the success estimates, as in a mission (default off: they never steer "
                        "the agent, so the same moves fly faster without them)")
    from xdrone.scenario.campaign import add_cluster_arguments

    add_cluster_arguments(p)


def wind(text: str | None) -> tuple[float, float]:
    """--wind "S,G" as (mean, gust) in m/s; XdroneError for anything else."""
    if text is None:
        return (0.0, 0.0)
    try:
        speed, gust = (float(v) for v in text.split(","))
    except ValueError:
        raise XdroneError(f"--wind must be two numbers S,G in m/s (e.g. 6,2), got {text!r}") from None
    if not (0.0 <= speed <= 20.0 and 0.0 <= gust <= 15.0):
        raise XdroneError(f"--wind speed must lie in [0, 20] m/s and gust in [0, 15] m/s, got {text!r}")
    return speed, gust


def fly(agent, flights: int, range_noise: float, wind_sg: tuple[float, float], seed: int, steps: int | None,
        out: Path, cluster: str = "local", address: str | None = None, show_progress: bool = True,
        estimates: bool = True) -> list[dict]:
    """Fly the missions (the layouts and mission files of `xdrone fidelity --flight`, here or on Ray); one record
    per flight, in flight order. `estimates=False` flies them without the carried estimates (the command's default)."""
    from flightsim.world import WorldConfig
    from introspection.explainer import Explainer
    from introspection.replay import replay_log
    from learner.experiments.flight_evaluation import flight_record
    from xdrone.scenario.campaign import fly_missions
    from xdrone.scenario.flight_fidelity import FlightSettings, plan

    settings = FlightSettings(flights, seed, range_noise, wind_sg, 0, estimates)
    config = WorldConfig(respawn=(agent.task == "non-episodic"))
    planned = plan(agent.task, Path(agent.path), settings, out, "evaluate", steps)
    records = []
    runs = fly_missions([p.mission for p in planned], cluster, address, "evaluate", show_progress)
    for i, run in enumerate(runs):  # to its end: a Ray started for the campaign is shut down after the last
        p = planned[i]
        log = json.loads(run.flight_log.read_text()) if run.flight_log.exists() else {}
        # the decisions as the station had them: their readings tell which mailbox of the list the search began at
        expl = replay_log(run.tlog, Explainer()).explanations if run.tlog.exists() else []
        rec = flight_record(i, agent.task, p.start, p.mailboxes, log, config, expl)
        rec["error"] = rec["error"] or run.pilot_error or run.child_failure or ""
        records.append(rec)
        print(f"flight {i + 1}/{flights}: {rec['moves']} moves, {rec['finds']} find{'' if rec['finds'] == 1 else 's'}"
              f" (shortest path {rec['shortest']}), ended by {rec['ended_by'] or 'an error: ' + rec['error'][:80]}",
              flush=True)
    return records


def run(args: argparse.Namespace) -> int:
    """Fly, score, write evaluation.json, evaluation.md and evaluation.png; print the table."""
    if args.flight < 1:
        raise XdroneError(f"--flight must be at least 1 mission, got {args.flight}")
    if not 0.0 <= args.range_noise <= 10.0:
        raise XdroneError(f"--range-noise must lie in [0, 10] m, got {args.range_noise}")
    if args.steps is not None and args.steps < 1:
        raise XdroneError(f"--steps must be at least 1, got {args.steps}")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise XdroneError(f"--out {args.out} is a file; give a folder")
    wind_sg = wind(args.wind)
    from xdrone.scenario.campaign import check_cluster

    check_cluster(args.cluster, args.address)
    from learner.dqn.model_io import load_agent

    agent = load_agent(args.model)
    if args.steps is not None and agent.task == "episodic":
        raise XdroneError("--steps is for non-episodic models (an episodic mission flies one episode)")
    out = args.out or Path("runs") / f"evaluate-{Path(agent.path).parent.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    from learner.experiments.flight_evaluation import figure, format_table, summarise

    t0 = time.perf_counter()
    records = fly(agent, args.flight, args.range_noise, wind_sg, args.seed, args.steps, out, args.cluster, args.address,
                  estimates=args.estimates)
    result = {"model": str(agent.path), "task": agent.task, "obs_mode": agent.obs_mode, "range_noise": args.range_noise,
              "wind": list(wind_sg), "seed": args.seed, "estimates": args.estimates, "records": records,
              "summary": summarise(agent.task, records)}
    (out / "evaluation.json").write_text(json.dumps(result, indent=2))
    table = format_table(result)
    (out / "evaluation.md").write_text(table + "\n")
    figure(out / "evaluation.png", result)
    print(table)
    where = "" if args.cluster == "local" else " on Ray"
    print(f"evaluate: {args.flight} flights{where} in {time.perf_counter() - t0:.0f} s; output: {out}")
    return 0
