"""`xdrone fidelity --flight N`: N missions through the whole stack, what the station said against what happened.

Each mission is a real run of `xdrone mission` (vehicle, pilot and station as processes over MAVLink,
`--speedup max`), with a random mailbox layout and start drawn from the seed, and the sensor noise,
wind and step budget asked for. The station's explanations are regenerated from each flight's tlog
(the replay is identical to the live station) and scored by `learner.estimates.flight_audit`.
With `--cluster ray` the missions fly at once as Ray tasks (`xdrone.scenario.campaign`) and are scored
in flight order as they come back, so the figures are the local run's.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from flightsim.world import WorldConfig
from xdrone.scenario.campaign import Mission, fly_missions

NON_EPISODIC_STEPS = 200
"""Steps a non-episodic flight searches for (without a step budget)."""
MAILBOXES = 30
"""Mailboxes laid out for a non-episodic flight, spawned in order."""


@dataclass(frozen=True)
class FlightSettings:
    """What `--flight` flies."""

    flights: int
    seed: int = 0
    range_noise: float = 0.0
    wind: tuple[float, float] = (0.0, 0.0)
    """(mean speed, gust) in m/s; the direction is drawn per flight."""
    step_budget: int = 0
    estimates: bool = True
    """Each decision carries the success estimates (`[run] estimates`); they never steer the agent, so an evaluation
    of the agent alone flies without them, faster, while the fidelity audit needs them."""


def layout(task: str, config: WorldConfig, rng: np.random.Generator) -> tuple[list[tuple[float, float]], tuple[int, int]]:
    """Random mailboxes (cell centres) and a start cell not already at the first one."""
    cells, size = config.cells, config.cell
    n = 1 if task == "episodic" else MAILBOXES
    picks = rng.integers(0, cells, size=(n, 2))
    boxes = [((int(a) + 0.5) * size, (int(b) + 0.5) * size) for a, b in picks]
    while True:
        start = (int(rng.integers(0, cells)), int(rng.integers(0, cells)))
        if (start[0] + 0.5) * size != boxes[0][0] or (start[1] + 0.5) * size != boxes[0][1]:
            return boxes, start


def mission_toml(name: str, model: Path, task: str, seed: int, boxes: list, start: tuple[int, int],
                 settings: FlightSettings, direction: float) -> str:
    """The mission file of one audit flight."""
    if task == "episodic":
        run = "episodes = 1"
    else:
        run = f"steps = {settings.step_budget or NON_EPISODIC_STEPS}"
    if settings.step_budget:
        run += f"\nstep_budget = {settings.step_budget}"
    if not settings.estimates:
        run += "\nestimates = false"
    speed, gust = settings.wind
    return "\n".join([
        "[mission]", f'name = "{name}"', f'task = "{task}"', f"seed = {seed}", f"model = {json.dumps(str(model))}",
        'speedup = "max"', "timeout_s = 3600", "",
        "[world]", "size = 40.0", f"mailboxes = {json.dumps([list(b) for b in boxes])}", "",
        "[flight]", "altitude = 5.0", f"start = [{start[0]}, {start[1]}]", "",
        "[wind]", f"speed = {speed}", f"gust = {gust}", f"direction = {direction:.1f}", "",
        "[sensors]", f"range_noise = {settings.range_noise}", f"seed = {seed}", "",
        "[run]", run, ""])


@dataclass(frozen=True)
class Planned:
    """One flight of a campaign: the mission to fly and the layout it flies."""

    mission: Mission
    mailboxes: list[tuple[float, float]]
    start: tuple[int, int]


def plan(task: str, model_path: Path, settings: FlightSettings, out: Path, name: str,
         steps: int | None = None) -> list[Planned]:
    """The campaign's missions, drawn from the seed in order: layout, start and wind direction per flight.

    `steps` replaces a non-episodic mission's step count (`xdrone evaluate --steps`)."""
    config = WorldConfig(respawn=(task == "non-episodic"))
    rng = np.random.default_rng(settings.seed)
    model = model_path.resolve()
    planned = []
    for i in range(settings.flights):
        boxes, start = layout(task, config, rng)
        direction = float(rng.uniform(0.0, 360.0))
        text = mission_toml(f"{name}-{i:03d}", model, task, settings.seed * 1000 + i, boxes, start, settings, direction)
        if task == "non-episodic" and steps is not None and not settings.step_budget:
            text = text.replace(f"steps = {NON_EPISODIC_STEPS}", f"steps = {steps}")
        planned.append(Planned(Mission(text, out / f"flight-{i:03d}", model), boxes, start))
    return planned


def fly_audit(model_path: Path, task: str, obs_mode: str, model, settings: FlightSettings, out: Path,
              say: Callable[[str], None] = print, cluster: str = "local", address: str | None = None,
              show_progress: bool = True) -> dict:
    """Fly the missions (here or on Ray), score them, write fidelity.json and reliability.png into `out`."""
    from introspection.explainer import Explainer
    from introspection.replay import replay_log
    from learner.estimates.flight_audit import Flight, Scored, score_flight, summarise
    from learner.estimates.rollouts import greedy_layers

    config = WorldConfig(respawn=(task == "non-episodic"))
    layers = greedy_layers(model)
    scored = Scored()
    # the scoring's own stream: the flights' layouts must not depend on how many draws the truth takes
    truth_rng = np.random.default_rng([settings.seed, 1])
    flights = []
    out.mkdir(parents=True, exist_ok=True)
    planned = plan(task, model_path, settings, out, "fidelity")
    runs = fly_missions([p.mission for p in planned], cluster, address, "fidelity", show_progress)
    # scored in flight order whatever order Ray finishes them in: the truth's stream runs through the flights
    for i, run in enumerate(runs):  # to its end: a Ray started for the campaign is shut down after the last
        boxes, start = planned[i].mailboxes, planned[i].start
        log = json.loads(run.flight_log.read_text()) if run.flight_log.exists() else {}
        expl = replay_log(run.tlog, Explainer()).explanations if run.tlog.exists() else []
        f = Flight(expl, log, boxes, settings.range_noise, 0.0, "mission.toml")
        score_flight(f, layers, obs_mode, config, scored, truth_rng)
        flights.append({"flight": i, "start": list(start), "mailbox": list(boxes[0]), "steps": len(log.get("steps", [])),
                        "finds": log.get("finds", 0), "ended_by": log.get("ended_by", ""), "decisions": len(expl),
                        "pilot_exit": run.pilot_code, "error": run.pilot_error or run.child_failure})
        say(f"flight {i + 1}/{settings.flights}: {flights[-1]['steps']} steps, {flights[-1]['finds']} "
            f"find{'' if flights[-1]['finds'] == 1 else 's'}, {len(expl)} decisions, ended by "
            f"{flights[-1]['ended_by'] or 'an error: ' + flights[-1]['error'][:80]}")
    result = {"mode": "flight", "task": task, "obs_mode": obs_mode, "model": str(model_path),
              "settings": {"flights": settings.flights, "seed": settings.seed, "range_noise": settings.range_noise,
                           "wind": list(settings.wind), "step_budget": settings.step_budget},
              "flights": flights, **summarise(scored)}
    (out / "fidelity.json").write_text(json.dumps(result, indent=2, default=_plain))
    if scored.p:
        from introspection.fidelity_figures import reliability_figure

        reliability_figure(out / "reliability.png", {"rollout (flown)": np.array(scored.p)[:, None]},
                           np.array(scored.y)[:, None], f"{task} / {obs_mode}: {settings.flights} flights")
    return result


def _plain(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(type(v))


def format_flight(result: dict) -> str:
    """The flight figures as the README reports them."""
    def f(v, fmt="{:.3f}"):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)

    s, st, c, fl = result.get("success", {}), result.get("steps", {}), result.get("claims", {}), result["flags"]
    lines = [f"{result['task']} / {result['obs_mode']}: {result['settings']['flights']} flights, "
             f"{result['decisions']} decisions ({result['censored']} censored: the flight ended before their horizon)"]
    if s:
        lines.append(f"success: base rate {f(s['base_rate'])}, mean estimate {f(s['mean_estimate'])}, Brier "
                     f"{f(s['brier'], '{:.4f}')} (base rate's {f(s['base_rate_brier'], '{:.4f}')}), skill "
                     f"{f(s['brier_skill'], '{:.2f}')}, ECE {f(s['ece'])}")
    if st:
        lines.append(f"expected steps: predicted {f(st['mean_predicted'], '{:.1f}')}, flown {f(st['mean_flown'], '{:.1f}')}"
                     f" (bias {f(st['bias'], '{:+.1f}')}, MAE {f(st['mae'], '{:.2f}')} = "
                     f"{f(st['mae_over_mean'], '{:.0%}')} of the mean), 80 % interval holds "
                     f"{f(st['interval_coverage'], '{:.0%}')}")
    if c:
        lines.append(f"claims: {f(c['share_with_claims'], '{:.0%}')} of decisions carry one; precision "
                     f"{f(c['all']['precision'], '{:.1%}')} of {c['all']['claims']} ({c['all']['tie']} ties)")
    lines.append(f"flagged: {fl['flagged']} of {result['decisions']}; another move >= 2 steps quicker by the estimate: "
                 f"{fl['another_move_2_steps_quicker']}, of those flagged {fl['of_those_flagged']}")
    return "\n".join(lines)
