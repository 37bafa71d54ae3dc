"""`xdrone fidelity --flight`: missions flown through the whole stack, the station's words against each flight."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flightsim.world import WorldConfig
from introspection.explainer import Explainer
from learner.estimates.flight_audit import horizon, mailboxes_at, outcome
from protocol.decision import Decision
from xdrone.scenario.flight_fidelity import FlightSettings, layout, mission_toml

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def _xdrone(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "xdrone.cli", *args], capture_output=True, text=True, timeout=timeout)


def _explained(step: int, steps_left: int = 0, task: int = 0):
    d = Decision(step=step, action=0, q=(1.0, 0.5, 0.2, 0.1), r_max=100.0, task=task, steps_left=steps_left)
    return Explainer(method="paper").explain(d)


def test_outcome_is_the_next_find_within_the_horizon() -> None:
    """Found 5 steps later within 10: success in 5 steps; after the horizon: failure with its steps; none: censored."""
    e = _explained(step=3, steps_left=10)
    assert horizon(e) == 10
    assert outcome(e, [8, 30], flown=40) == (1.0, 5.0)
    assert outcome(e, [20], flown=40) == (0.0, 17.0)
    y, steps = outcome(e, [], flown=40)  # lived through the whole horizon, no find
    assert y == 0.0 and math.isnan(steps)
    y, _ = outcome(e, [], flown=13)  # a budget of 13 steps: the horizon was 10, all flown
    assert y == 0.0
    y, _ = outcome(e, [], flown=6)  # the mission stopped at its own step count 3 steps later: says nothing
    assert y is None


def test_horizon_without_a_carried_one_is_the_episode_limit() -> None:
    """Old decisions (no steps_left): the episode's steps left, 150 for the non-episodic task."""
    assert horizon(_explained(step=40)) == 110
    assert horizon(_explained(step=40, task=1)) == 150


def test_the_truth_takes_the_mailbox_the_readings_came_from() -> None:
    """A vehicle that found the list's first mailbox on the way to the start: the search's readings fit the second
    and third, and the claims' truth must be scored against those, not against the listed order from the first."""
    boxes = [(18.5, 20.5), (30.5, 38.5), (1.5, 5.5), (32.5, 37.5)]
    flown = [((16.5, 20.5), 0), ((17.5, 20.5), 0), ((30.5, 37.5), 1), ((29.5, 37.5), 1)]  # (position, finds so far)
    expl = []
    for step, ((n, e), found) in enumerate(flown):
        box = boxes[found + 1]
        d = Decision(step=step, action=0, q=(1.0, 0.5, 0.2, 0.1), r_max=100.0, task=1, north=n, east=e,
                     range_m=math.hypot(n - box[0], e - box[1]), found=found)
        expl.append(Explainer(method="paper").explain(d))
    assert mailboxes_at(expl, boxes).tolist() == [list(boxes[1]), list(boxes[1]), list(boxes[2]), list(boxes[2])]
    on_list = [replace(x, decision=replace(x.decision, range_m=math.hypot(x.decision.north - boxes[x.decision.found][0],
                                                                          x.decision.east - boxes[x.decision.found][1])))
               for x in expl]
    assert mailboxes_at(on_list, boxes).tolist() == [list(boxes[0]), list(boxes[0]), list(boxes[1]), list(boxes[1])]


def test_layouts_are_random_valid_and_seeded() -> None:
    """Mailboxes on cell centres inside the square, the start elsewhere, the same for the same seed."""
    config = WorldConfig()
    a = layout("non-episodic", config, np.random.default_rng(4))
    assert a == layout("non-episodic", config, np.random.default_rng(4))
    boxes, start = a
    assert len(boxes) > 1 and all(0 < n < config.size and 0 < e < config.size for n, e in boxes)
    assert all((n / config.cell - 0.5).is_integer() for n, _ in boxes)
    assert layout("episodic", config, np.random.default_rng(5)) != layout("episodic", config, np.random.default_rng(6))
    text = mission_toml("x", Path("/m/model.zip"), "episodic", 3, boxes[:1], start,
                        FlightSettings(1, range_noise=0.5, wind=(8.0, 3.0), step_budget=25), 90.0)
    assert "step_budget = 25" in text and "range_noise = 0.5" in text and "gust = 3.0" in text


@pytest.mark.parametrize("args, match", [
    (("--flight", "0"), "--flight must be at least 1"),
    (("--flight", "1", "--wind", "8"), "--wind must be two numbers"),
    (("--flight", "1", "--wind", "30,1"), "--wind speed must lie in"),
    (("--wind", "8,3"), "add --flight N"),
    (("--flight", "1", "--step-budget", "-2"), "--step-budget must be 0"),
])
def test_bad_flight_options_get_one_line(args: tuple[str, ...], match: str) -> None:
    """A clear one-line error and exit 2, before anything flies."""
    res = _xdrone("fidelity", "--model", str(MODELS / "episodic-belief"), *args, timeout=120)
    assert res.returncode != 0 and match in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_flight_fidelity_scores_a_flown_mission(tmp_path: Path) -> None:
    """One noisy, budgeted flight: every figure is written and adds up with the flight's own log."""
    out = tmp_path / "fid"
    res = _xdrone("fidelity", "--model", str(MODELS / "episodic-belief"), "--flight", "1", "--seed", "3",
                  "--range-noise", "0.5", "--step-budget", "60", "--out", str(out))
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    doc = json.loads((out / "fidelity.json").read_text())
    (flight,) = doc["flights"]
    assert flight["pilot_exit"] == 0 and flight["steps"] <= 60 and flight["decisions"] == flight["steps"]
    assert doc["decisions"] == flight["decisions"] == doc["scored"] + doc["censored"]
    assert doc["settings"]["step_budget"] == 60 and doc["settings"]["range_noise"] == 0.5
    claims = doc["claims"]
    assert claims["decisions"] == doc["decisions"] and claims["all"]["claims"] >= claims["with_claims"] > 0
    assert doc["flags"]["of_those_flagged"] == doc["flags"]["another_move_2_steps_quicker"]
    if doc["scored"]:
        assert 0.0 <= doc["success"]["brier"] <= 1.0 and (out / "reliability.png").stat().st_size > 1000
    log = json.loads((out / "flight-000" / "flight.json").read_text())
    assert log["ended_by"] in ("step budget", "episodes") and "claims" in res.stdout
