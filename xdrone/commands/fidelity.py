"""`xdrone fidelity`: how true each success estimator is for a trained model, against Monte-Carlo outcomes."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from protocol.errors import XdroneError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone fidelity`."""
    p.add_argument("--model", required=True, help="trained model (model.zip or its folder)")
    p.add_argument("--task", default=None, help="episodic or non-episodic (default: the model's)")
    p.add_argument("--states", type=int, default=1000, help="decision states per set, on- and off-policy (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampled states and rollouts (default 0)")
    p.add_argument("--sigma", type=float, default=0.0, help="chance that a move is not executed (default 0, the grid)")
    p.add_argument("--range-noise", type=float, default=0.0, help="range sensor noise in metres (default 0, the grid)")
    p.add_argument("--repeats", type=int, default=None,
                   help="truth rollouts per state and action (default 1 when deterministic, 16 when random)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/fidelity-<model>-<time>)")
    p.add_argument("--flight", type=int, default=None, metavar="N",
                   help="instead of the grid audit, fly N missions through the whole stack (vehicle, pilot, station) "
                        "with random layouts and starts, and score what the station said against each flight")
    p.add_argument("--wind", default=None, metavar="S,G", help="with --flight: mean wind S and gust G in m/s")
    p.add_argument("--step-budget", type=int, default=0, metavar="K",
                   help="with --flight: the missions' step budget (0 = none)")
    from xdrone.scenario.campaign import add_cluster_arguments

    add_cluster_arguments(p)


def _wind(text: str | None) -> tuple[float, float]:
    """--wind "S,G" as two speeds in m/s."""
    if text is None:
        return (0.0, 0.0)
    try:
        speed, gust = (float(v) for v in text.split(","))
    except ValueError:
        raise XdroneError(f"--wind must be two numbers S,G in m/s (e.g. 8,3), got {text!r}") from None
    if not (0.0 <= speed <= 20.0 and 0.0 <= gust <= 15.0):
        raise XdroneError(f"--wind speed must lie in [0, 20] m/s and gust in [0, 15] m/s, got {text!r}")
    return speed, gust


def run(args: argparse.Namespace) -> int:
    """Sample states, measure, score, write fidelity.json, fidelity.csv and the figures; print the table."""
    if args.states < 10:
        raise XdroneError(f"--states must be at least 10, got {args.states}")
    if not 0.0 <= args.sigma < 1.0:
        raise XdroneError(f"--sigma must lie in [0, 1), got {args.sigma}")
    if not 0.0 <= args.range_noise <= 10.0:
        raise XdroneError(f"--range-noise must lie in [0, 10] m, got {args.range_noise}")
    if args.repeats is not None and args.repeats < 1:
        raise XdroneError(f"--repeats must be at least 1, got {args.repeats}")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise XdroneError(f"--out {args.out} is a file; give a folder")
    if args.flight is not None and args.flight < 1:
        raise XdroneError(f"--flight must be at least 1 mission, got {args.flight}")
    if args.step_budget < 0:
        raise XdroneError(f"--step-budget must be 0 (none) or more steps, got {args.step_budget}")
    if args.flight is None and (args.wind is not None or args.step_budget):
        raise XdroneError("--wind and --step-budget apply to flights: add --flight N")
    if args.flight is None and (args.cluster != "local" or args.address is not None):
        raise XdroneError("--cluster and --address apply to flights: add --flight N")
    wind = _wind(args.wind)
    from xdrone.scenario.campaign import check_cluster

    check_cluster(args.cluster, args.address)
    from learner.estimates.fidelity import FidelitySettings, run_fidelity
    from learner.dqn.model_io import load_agent

    agent = load_agent(args.model, args.task)
    out = args.out or Path("runs") / time.strftime(f"fidelity-{agent.path.parent.name}-%Y%m%d-%H%M%S", time.gmtime())
    if args.flight is not None:
        from xdrone.scenario.flight_fidelity import FlightSettings, fly_audit, format_flight

        flight = FlightSettings(args.flight, args.seed, args.range_noise, wind, args.step_budget)
        t0 = time.perf_counter()
        result = fly_audit(agent.path, agent.task, agent.obs_mode, agent.model, flight, out,
                           say=lambda msg: print(f"fidelity: {msg}", flush=True), cluster=args.cluster,
                           address=args.address)
        print(format_flight(result))
        where = "" if args.cluster == "local" else " on Ray"
        print(f"fidelity: {args.flight} flights{where} in {time.perf_counter() - t0:.0f} s; output: {out}")
        return 0
    settings = FidelitySettings(args.states, args.seed, args.sigma, args.range_noise, args.repeats)
    t0 = time.perf_counter()
    result = run_fidelity(agent.model, agent.path.parent, agent.task, agent.obs_mode, settings, out,
                          progress=lambda msg: print(f"fidelity: {msg}", flush=True))
    print(format_table(result))
    print(f"fidelity: {2 * args.states} states x 4 actions, truth in {result['truth_seconds']:.1f} s, "
          f"all in {time.perf_counter() - t0:.1f} s; output: {out}")
    return 0


def format_table(result: dict) -> str:
    """The estimators side by side, as the README shows them."""
    def f(v, fmt="{:.3f}"):
        return "-" if v is None else fmt.format(v)

    lines = [f"{result['task']} / {result['obs_mode']}: base rate {result['base_rate']:.3f} "
             f"(its Brier {result['base_rate_brier']:.4f}); truth from {result['truth_repeats']} rollout(s) per pair",
             f"{'method':<15}{'Brier':>8}{'skill':>8}{'ECE':>7}{'AUROC':>7}{'rho':>7}{'order':>7}{'steps':>7}{'claims':>8}{'us/dec':>8}"]
    for name, m in result["methods"].items():
        if not m["available"]:
            lines.append(f"{name:<15}  not carried by these decisions (model trained without the recorder)")
            continue
        star = " *" if name == result["default"] else ""
        lines.append(f"{name:<15}{f(m['brier'], '{:.4f}'):>8}{f(m['brier_skill'], '{:.2f}'):>8}{f(m['ece']):>7}"
                     f"{f(m['auroc'], '{:.2f}'):>7}{f(m['spearman'], '{:.2f}'):>7}"
                     f"{f(m['ordering_agreement'], '{:.0%}'):>7}{f(m.get('steps_mae'), '{:.1f}'):>7}"
                     f"{f(m.get('claim_precision', {}).get('all'), '{:.1%}'):>8}"
                     f"{m['seconds_per_decision'] * 1e6:>8.0f}{star}")
    lines.append("* the station's default; order = ordering agreement (true gap >= 10 points); "
                 "steps = mean absolute error of expected steps; claims = claim precision (the share of the "
                 "texts' stated orders the truth confirms, ties aside)")
    return "\n".join(lines)
