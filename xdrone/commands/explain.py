"""`xdrone explain`: the four success probabilities and the explanation for one state."""

from __future__ import annotations

import argparse

from protocol.errors import XdroneError
from protocol.state import CHANGE_STEPS


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone explain`."""
    p.add_argument("--model", required=True, help="a trained model (model.zip or its folder)")
    p.add_argument("--x", type=int, required=True, help="north cell index (0..39)")
    p.add_argument("--y", type=int, required=True, help="east cell index (0..39)")
    p.add_argument("--distance", type=float, required=True, help="range to the mailbox in metres")
    p.add_argument("--task", default=None, help="episodic or non-episodic (default: from the model's train.json)")
    p.add_argument("--delta", default="0", metavar="DM",
                   help=f"history, history2 and belief modes: last range change in decimetres, a whole number in "
                        f"-{CHANGE_STEPS}..{CHANGE_STEPS} (default 0)")
    p.add_argument("--prev", default=None, help="history, history2 and belief modes: previous action name")
    p.add_argument("--delta-before", default="0", metavar="DM",
                   help="history2 mode: the range change of the step before --delta, decimetres (default 0)")
    p.add_argument("--prev-before", default=None,
                   help="history2 mode: the action before --prev (default none: the state after the first move)")
    p.add_argument("--step", type=int, default=0, help="episodic: steps already taken in the episode (default 0)")
    from xdrone.method_option import add_method_argument

    add_method_argument(p)


def parse_delta(text: str, option: str = "--delta") -> int:
    """The --delta value: a whole number of decimetres in -CHANGE_STEPS..CHANGE_STEPS; XdroneError otherwise."""
    try:
        value = int(str(text).strip())
    except ValueError:
        value = None
    if value is None or not -CHANGE_STEPS <= value <= CHANGE_STEPS:
        raise XdroneError(f"{option} is a range change in decimetres, a whole number in "
                          f"-{CHANGE_STEPS}..{CHANGE_STEPS} (a 1 m move changes the range by at most 1 m); "
                          f"got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    """Print the probabilities and the sentences for one state."""
    import numpy as np

    from flightsim.world import WorldConfig
    from introspection.sentences import explain_choice, explain_why_not
    from learner.dqn.model_io import load_agent
    from learner.task.observation import discretise, encode
    from learner.policy import q_values
    from learner.task.rewards import max_reward
    from learner.dqn.training_history import probabilities_for
    from protocol.actions import ACTIONS, action_index
    from protocol.state import Discrete

    cfg = WorldConfig()
    if not (0 <= args.x < cfg.cells and 0 <= args.y < cfg.cells):
        raise XdroneError(f"--x and --y must be cell indices 0..{cfg.cells - 1}, got ({args.x}, {args.y})")
    if not (np.isfinite(args.distance) and 0 <= args.distance <= cfg.max_range):
        raise XdroneError(f"--distance must be in [0, {cfg.max_range:.1f}] m, got {args.distance}")
    delta = parse_delta(args.delta)
    delta_before = parse_delta(args.delta_before, "--delta-before")
    try:
        prev = -1 if args.prev is None else action_index(args.prev)
        prev_before = -1 if args.prev_before is None else action_index(args.prev_before)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    if not 0 <= args.step < 150:
        raise XdroneError(f"--step must lie in 0..149 (the episodic limit is 150 steps), got {args.step}")
    agent = load_agent(args.model, args.task)
    x, y, d = discretise(cfg, cfg.cell_centre(args.x), cfg.cell_centre(args.y), args.distance)
    state = Discrete(x, y, d, delta, prev, delta_before, prev_before).seen_in(agent.obs_mode)
    if agent.obs_mode == "belief":
        # The command line gives one reading: the belief is what that reading alone allows, as at a start.
        from dataclasses import replace

        from learner.task.observation import ObservationBuilder

        first = ObservationBuilder(agent.obs_mode, cfg)
        first.reset(cfg.cell_centre(x), cfg.cell_centre(y), args.distance)
        state = replace(state, belief=first.discrete.belief)
    obs = encode(agent.obs_mode, state, cfg)
    q = q_values(agent.model, obs[None])[0]
    chosen = int(q.argmax())
    steps = [float("nan")] * len(ACTIONS)
    if args.method == "paper":
        p, source = probabilities_for(agent, state, q, max_reward(agent.task))
        sentence = explain_choice(p, chosen)
        why_not = lambda i: explain_why_not(p, chosen, i)  # noqa: E731
    else:
        e = method_explanation(agent, args, cfg, state, obs, q)
        p, steps, source = e.probabilities, e.steps, f"the {e.method} method"
        from introspection.sentences import honest_choice

        sentence = honest_choice(e.estimate, chosen) if e.method != "paper" else e.long.rstrip(".")
        why_not = lambda i: e.why_not(i)[1]  # noqa: E731
    print(f"state: x={x} y={y} distance={d} m ({agent.obs_mode} observation, {agent.task} task)")
    for (change, action), when in zip(state.memory(agent.obs_mode), ("", " before")):
        print(f"       last range change{when} {change:+d} dm, previous action{when} "
              f"{ACTIONS[action] if action >= 0 else 'none'}")
    if state.belief:
        *shares, count, moves = state.belief
        print(f"       belief from this one reading: {count} cells possible, about {moves} moves away; "
              + ", ".join(f"{a} {s} %" for a, s in zip(ACTIONS, shares)))
    for i, a in enumerate(ACTIONS):
        mark = "  <- chosen" if i == chosen else ""
        more = f"   about {steps[i]:.0f} steps" if steps[i] == steps[i] else ""
        print(f"  {a:<9} Q = {q[i]:9.3f}   P = {p[i] * 100:5.1f} %{more}{mark}")
    print(f"(normalised over {source})" if args.method == "paper" else f"(estimated by {source})")
    print(sentence + ".")
    for i in np.argsort(p):
        if i != chosen:
            print(f"Why not {ACTIONS[i]}? " + why_not(int(i)) + ".")
            break
    return 0


def method_explanation(agent, args: argparse.Namespace, cfg, state, obs, q):
    """The station's explanation of this one state with `--method`: the decision the pilot would send."""
    import numpy as np

    from introspection.explainer import Explainer
    from learner.estimates.decision_estimates import EstimateSource
    from learner.task.rewards import max_reward
    from learner.estimates.rollouts import Drones
    from protocol.decision import Decision, state_fields
    from protocol.state import OBS_MODES
    from protocol.tasks import TASKS

    world = type(cfg)(respawn=agent.task == "non-episodic")
    source = EstimateSource.for_model(agent.model, agent.path.parent, agent.obs_mode, world)
    north, east = cfg.cell_centre(state.x), cfg.cell_centre(state.y)
    drones = Drones.at(state, args.distance)
    left = 150 - args.step if agent.task == "episodic" else 150
    carried = source.compute(obs[None], drones, [np.array([[north, east, args.distance]])], np.array([left]))[0]
    decision = Decision(step=args.step, action=int(q.argmax()), q=tuple(map(float, q)), r_max=max_reward(agent.task),
                        task=TASKS.index(agent.task), obs_mode=OBS_MODES.index(agent.obs_mode), **state_fields(state),
                        north=north, east=east, range_m=args.distance, estimates=carried)
    return Explainer(method=args.method).explain(Decision.from_floats(decision.to_floats()))
