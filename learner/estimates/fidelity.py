"""`xdrone fidelity`: every success estimator of a trained model scored against Monte-Carlo truth.

States and truth come from `learner.estimates.truth`; each state becomes the decision the pilot would send
(round-tripped through the wire format, so the numbers are the ones a station decodes), and each
estimator of `introspection.estimators` says its probabilities. The paper's method sees every
state for the first time, as in every flight. Writes `fidelity.json`, `fidelity.csv` (one row
per state and action), `reliability.png` and `by_action.png`.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from flightsim.world import WorldConfig
from introspection import metrics
from introspection.claim_check import claim_scores
from introspection.contrast import contrast
from introspection.estimators import DEFAULT, METHODS, make_estimator
from learner.estimates.decision_estimates import EstimateSource
from learner.task.rewards import max_reward
from learner.estimates.rollout_estimate import RolloutSettings
from learner.estimates.rollouts import observe, q_forward
from learner.estimates.truth import States, off_policy, on_policy, outcomes
from protocol.actions import ACTIONS
from protocol.decision import Decision, state_fields
from protocol.state import OBS_MODES, Discrete
from protocol.tasks import TASKS

RANDOM_REPEATS = 16
"""Rollouts per (state, action) for the truth when outcomes are random (sigma > 0 or range noise)."""


@dataclass(frozen=True)
class FidelitySettings:
    """What the audit samples and how the world behaves."""

    states: int = 1000
    """Decision states per set (on-policy and off-policy)."""
    seed: int = 0
    sigma: float = 0.0
    """Chance that a move is not executed."""
    range_noise: float = 0.0
    """Standard deviation of the range reading (metres)."""
    repeats: int | None = None
    """Truth rollouts per (state, action); default 1 when outcomes are deterministic, else 16."""

    def truth_repeats(self) -> int:
        """The number of truth rollouts per (state, action) this setting uses."""
        if self.repeats is not None:
            return self.repeats
        return RANDOM_REPEATS if (self.sigma > 0 or self.range_noise > 0) else 1


def decisions_of(states: States, q: np.ndarray, task: str, mode: str, config: WorldConfig, sigma: float,
                 source: EstimateSource, range_noise: float) -> list[Decision]:
    """The decision message the pilot would send at each state, decoded as a station decodes it."""
    obs = observe(states.drones, mode, config)
    carried = source.compute(obs, states.drones, states.history, states.steps_left, sigma, range_noise)
    d = states.drones
    r_max = max_reward(task)
    keys_all = obs_keys(obs, mode, config)
    out = []
    for i in range(len(states)):
        state = Discrete.from_key(keys_all[i], mode)  # (x, y, d) and what the mode remembers, as the agent saw them
        dec = Decision(step=int(states.step[i]), action=int(q[i].argmax()), q=tuple(map(float, q[i])), r_max=r_max,
                       task=TASKS.index(task), sigma=sigma, obs_mode=OBS_MODES.index(mode), **state_fields(state),
                       north=float((d.cell[i, 0] + 0.5) * config.cell), east=float((d.cell[i, 1] + 0.5) * config.cell),
                       range_m=float(d.seen_range[i]), estimates=carried[i])
        out.append(Decision.from_floats(dec.to_floats()))
    return out


def obs_keys(obs: np.ndarray, mode: str, config: WorldConfig) -> np.ndarray:
    """Discrete (x, y, d, ...) of encoded observations."""
    from learner.task.observation import distance_bins
    from learner.dqn.training_estimates import state_keys

    return state_keys(obs, mode, config.cells, distance_bins(config))


def estimates_of(decisions: list[Decision], method: str,
                 orders: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float, int, list]:
    """(success (N, 4), steps (N, 4), seconds per decision, decisions it could not estimate, claims per decision).

    `orders`: the rollout estimate's steps order per state, which a flight's companion message carries to the
    station, so that the claims are the ones the station would state."""
    est = make_estimator(method)
    p = np.full((len(decisions), len(ACTIONS)), np.nan)
    steps = np.full_like(p, np.nan)
    claims: list = []
    missing = 0
    t0 = time.perf_counter()
    for i, dec in enumerate(decisions):
        est.reset()  # every state is a first visit, as in a flight
        e = est.estimate(dec)
        if e is None:
            missing += 1
            claims.append(())
            continue
        p[i] = e.success
        steps[i] = e.steps
        if orders is not None and method == "rollout":
            e = replace(e, steps_order=tuple(map(tuple, orders[i])))
        claims.append(contrast(e, dec.action).claims if method != "paper" else ())
    return p, steps, (time.perf_counter() - t0) / max(len(decisions), 1), missing, claims


def run_fidelity(model, folder: Path | None, task: str, mode: str, settings: FidelitySettings, out: Path,
                 progress: Callable[[str], None] | None = None,
                 rollout: RolloutSettings | None = None, figures: bool = True) -> dict:
    """Sample states, measure the truth, score every estimator; write the artefacts into `out`."""
    say = progress or (lambda _msg: None)
    config = WorldConfig(respawn=(task == "non-episodic"))
    rng = np.random.default_rng(settings.seed)
    source = EstimateSource.for_model(model, folder, mode, config, settings.seed, rollout)
    layers = source.layers
    repeats = settings.truth_repeats()
    sets = []
    t_truth = 0.0
    for kind in ("on-policy", "off-policy"):
        say(f"{kind}: sampling {settings.states} states")
        t0 = time.perf_counter()
        states = (on_policy(layers, task, mode, config, settings.states, rng, settings.sigma, settings.range_noise)
                  if kind == "on-policy" else off_policy(task, mode, config, settings.states, rng, settings.range_noise))
        y, ys, se = outcomes(layers, mode, config, states, repeats, settings.sigma, settings.range_noise, rng)
        t_truth += time.perf_counter() - t0
        say(f"{kind}: truth from {repeats} rollout(s) per state and action; estimating")
        q = q_forward(layers, observe(states.drones, mode, config))
        decisions = decisions_of(states, q, task, mode, config, settings.sigma, source, settings.range_noise)
        sets.append((kind, states, y, ys, q, decisions, source.orders, se))
    n_all = sum(len(s[1]) for s in sets)
    y_all = np.concatenate([s[2] for s in sets])
    ys_all = np.concatenate([s[3] for s in sets])
    se_all = np.concatenate([s[7] for s in sets])
    chosen_all = np.concatenate([s[4].argmax(axis=1) for s in sets])
    result: dict = {"task": task, "obs_mode": mode, "settings": asdict(settings), "truth_repeats": repeats,
                    "calibration_states": 0, "test_states": n_all, "truth_seconds": t_truth,
                    "base_rate": float(y_all.mean()), "base_rate_brier": metrics.base_rate_brier(y_all),
                    "default": DEFAULT, "methods": {}, "sets": {}}
    columns: dict[str, np.ndarray] = {}
    for method in METHODS:
        parts = [estimates_of(s[5], method, s[6]) for s in sets]
        p = np.concatenate([x[0] for x in parts])
        st = np.concatenate([x[1] for x in parts])
        missing = sum(x[3] for x in parts)
        pilot = source.seconds.get(method, 0.0) / n_all
        entry: dict = {"available": missing == 0, "missing": missing,
                       "seconds_per_decision": float(np.mean([x[2] for x in parts]) + pilot)}
        if missing == 0:
            entry |= metrics.scores(p, y_all, chosen_all)
            entry["steps_mae"] = metrics.steps_mae(st, np.where(y_all > 0, ys_all, np.nan))
            entry["chosen_not_best"] = float(np.mean(p[np.arange(n_all), chosen_all] < p.max(axis=1) - 1e-9))
            if method != "paper":  # the paper's sentence orders two rounded numbers; it makes no contrast claims
                checked = claim_scores([c for x in parts for c in x[4]], y_all, ys_all, se_all, repeats)
                entry["claim_precision"] = {k: checked[k]["precision"] for k in ("all", "success", "steps")}
                entry["claims"] = checked
            columns[method] = p
            off = 0
            for kind, states, y, _ys, q, _d, _o, _se in sets:
                n = len(states)
                result["sets"].setdefault(kind, {"base_rate": float(y.mean()), "states": n,
                                                 "base_rate_brier": metrics.base_rate_brier(y), "methods": {}})
                result["sets"][kind]["methods"][method] = metrics.scores(p[off:off + n], y, q.argmax(axis=1))
                off += n
        result["methods"][method] = entry
    out.mkdir(parents=True, exist_ok=True)
    (out / "fidelity.json").write_text(json.dumps(result, indent=2, default=_json_default))
    _write_csv(out / "fidelity.csv", sets, y_all, ys_all, columns)
    if not figures:
        return result
    from introspection.fidelity_figures import by_action_figure, reliability_figure

    reliability_figure(out / "reliability.png", columns, y_all, f"{task} / {mode}")
    by_action_figure(out / "by_action.png", columns, y_all, chosen_all, f"{task} / {mode}")
    return result


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(type(v))


def _write_csv(path: Path, sets, y_all: np.ndarray, ys_all: np.ndarray, columns: dict[str, np.ndarray]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["set", "state", "step", "steps_left", "north_cell", "east_cell", "mailbox_north", "mailbox_east",
                    "action", "chosen", "true_success", "true_steps", *[f"p_{m}" for m in columns]])
        row = 0
        for kind, states, _y, _ys, q, _d, _o, _se in sets:
            for i in range(len(states)):
                for a, name in enumerate(ACTIONS):
                    w.writerow([kind, i, int(states.step[i]), int(states.steps_left[i]), int(states.drones.cell[i, 0]),
                                int(states.drones.cell[i, 1]), float(states.drones.mailbox[i, 0]),
                                float(states.drones.mailbox[i, 1]), name, int(q[i].argmax() == a),
                                f"{y_all[row, a]:.4f}", f"{ys_all[row, a]:.2f}",
                                *[f"{columns[m][row, a]:.4f}" for m in columns]])
                row += 1
