"""`xdrone evaluate --flight`: an agent's figures from missions flown through the whole stack."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from cli_support import one_line_error, run_in_process
from introspection.explainer import Explainer
from protocol.decision import Decision
from learner.experiments.flight_evaluation import flight_record, format_table, summarise

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def _xdrone(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "xdrone.cli", *args], capture_output=True, text=True, timeout=timeout)


def _log(moves: int, finds: int, spm: float = 2.0, mah: float = 6.0) -> dict:
    return {"steps": [{}] * moves, "finds": finds, "seconds_per_move": spm, "mah_per_move": mah, "ended_by": "episodes"}


def test_the_figures_over_flights():
    """Success, moves over the shortest path (successes only), finds per 1000 moves, time and energy per find."""
    recs = [flight_record(0, "episodic", (0, 0), [(3.5, 4.5)], _log(14, 1)),   # shortest 3 + 4 = 7: 2.0x
            flight_record(1, "episodic", (10, 10), [(10.5, 15.5)], _log(5, 1)),  # shortest 5: 1.0x
            flight_record(2, "episodic", (0, 0), [(30.5, 30.5)], _log(150, 0))]  # no find
    s = summarise("episodic", recs)
    assert s["success"] == pytest.approx(2 / 3)
    assert s["moves_over_shortest"] == pytest.approx(1.5)
    assert s["finds_per_1000_moves"] == pytest.approx(1000 * 2 / 169)
    assert s["seconds_per_find"] == pytest.approx(2.0 * 169 / 2) and s["mah_per_find"] == pytest.approx(6.0 * 169 / 2)
    table = format_table({"model": "m", "range_noise": 1.0, "wind": [6.0, 2.0], "summary": s})
    assert "67%" in table and "1.50" in table and "6,2" in table


def test_the_shortest_path_starts_from_the_mailbox_the_readings_fit():
    """The vehicle found the list's first mailbox on the way to the start cell: the search's readings come from the
    second, so the shortest path is counted to it (as the flight audit scores the claims), not to the first."""
    boxes = [(18.5, 20.5), (30.5, 38.5), (1.5, 5.5)]
    flown = [(16.5, 20.5), (17.5, 20.5), (18.5, 20.5)]
    expl = [Explainer(method="paper").explain(Decision(step=i, action=0, q=(1.0, 0.5, 0.2, 0.1), r_max=100.0, task=1,
                                                       north=n, east=e, range_m=math.hypot(n - 30.5, e - 38.5)))
            for i, (n, e) in enumerate(flown)]
    rec = flight_record(0, "non-episodic", (16, 20), boxes, _log(3, 0), explanations=expl)
    assert rec["mailbox"] == [30.5, 38.5] and rec["shortest"] == (30 - 16) + (38 - 20)
    assert flight_record(0, "non-episodic", (16, 20), boxes, _log(3, 0))["mailbox"] == [18.5, 20.5]  # no decisions


def test_no_find_gives_no_per_find_figures():
    s = summarise("non-episodic", [flight_record(0, "non-episodic", (0, 0), [(20.5, 20.5)], _log(200, 0))])
    assert s["finds_per_1000_moves"] == 0.0 and s["seconds_per_find"] is None and "success" not in s


@pytest.mark.parametrize("args,words", [(["--flight", "0"], ["--flight", "at least 1"]),
                                        (["--flight", "1", "--wind", "6"], ["--wind", "S,G"]),
                                        (["--flight", "1", "--range-noise", "-1"], ["--range-noise"])])
def test_bad_options_are_one_line(args, words):
    one_line_error(_xdrone("evaluate", "--model", str(MODELS / "episodic-belief"), *args, timeout=120), *words)


FLIGHT = ("--model", str(MODELS / "episodic-belief"), "--flight", "1", "--range-noise", "1", "--seed", "1")
"""One episodic mission with a 1 m noise sensor: flown once without the estimates (the command's default), for the
figures and as the one the flight with them must equal."""


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("evaluate") / "off"
    return out, _xdrone("evaluate", *FLIGHT, "--out", str(out))


@pytest.mark.slow
def test_one_flight_through_the_stack(flown):
    """The table, the figure and the figures that the flight log holds."""
    out, res = flown
    assert res.returncode == 0, res.stdout + res.stderr
    result = json.loads((out / "evaluation.json").read_text())
    (rec,) = result["records"]
    assert rec["error"] == "" and rec["finds"] == 1 and rec["moves"] >= rec["shortest"] >= 1
    s = result["summary"]
    assert s["success"] == 1.0 and s["moves_over_shortest"] == pytest.approx(rec["moves"] / rec["shortest"])
    assert s["seconds_per_find"] > rec["moves"] and s["mah_per_find"] > 0  # a flown move takes more than a second
    assert (out / "evaluation.png").stat().st_size > 1000
    assert "| episodic |" in res.stdout and (out / "flight-000" / "mission.toml").exists()


def _missions_asked(monkeypatch, *args: str) -> list:
    """The missions `xdrone evaluate ARGS` would fly (caught before any flies: the run then stops with one line)."""
    from protocol.errors import XdroneError
    from xdrone.scenario import campaign

    asked = []

    def catch(missions, *rest, **kw):
        asked.extend(missions)
        raise XdroneError("caught before flying")

    monkeypatch.setattr(campaign, "fly_missions", catch)
    one_line_error(run_in_process("evaluate", "--model", str(MODELS / "episodic-belief"), "--flight", "2", *args),
                   "caught before flying")
    return asked


def test_the_estimates_are_off_unless_asked_and_the_option_reaches_the_pilot(monkeypatch, tmp_path):
    """The evaluation flies without the carried estimates (`[run] estimates = false`, the pilot's --no-estimates);
    --estimates keeps them; the fidelity audit, which scores them, keeps them too."""
    from xdrone.scenario.file import load_scenario
    from xdrone.scenario.flight_fidelity import FlightSettings, plan
    from xdrone.scenario.launcher import pilot_args

    def pilot(mission) -> list[str]:
        path = tmp_path / "m.toml"
        path.write_text(mission.toml)
        return pilot_args(load_scenario(path), "udpout:127.0.0.1:1", tmp_path / "f.json")

    off = _missions_asked(monkeypatch, "--out", str(tmp_path / "off"))
    on = _missions_asked(monkeypatch, "--out", str(tmp_path / "on"), "--estimates")
    assert len(off) == len(on) == 2
    assert all("--no-estimates" in pilot(m) for m in off) and not any("--no-estimates" in pilot(m) for m in on)
    # the same layouts, starts and world either way: only the one line differs
    assert [m.toml.replace("\nestimates = false", "") for m in off] == [m.toml for m in on]
    audit = plan("episodic", MODELS / "episodic-belief", FlightSettings(1), tmp_path / "audit", "fidelity")
    assert "--no-estimates" not in pilot(audit[0].mission)


@pytest.mark.slow
def test_the_estimates_never_steer_the_agent(tmp_path, flown):
    """The same flight (seed, layout, 1 m range noise) with and without the carried estimates: the same decisions
    and the same positions after every move; only the flight with them spent time on them."""
    logs = {"off": json.loads((flown[0] / "flight-000" / "flight.json").read_text())}
    res = _xdrone("evaluate", *FLIGHT, "--out", str(tmp_path / "on"), "--estimates")
    assert res.returncode == 0, res.stdout + res.stderr
    logs["on"] = json.loads((tmp_path / "on" / "flight-000" / "flight.json").read_text())
    off, on = logs["off"], logs["on"]
    assert off["finds"] == on["finds"] == 1 and len(off["steps"]) == len(on["steps"]) >= 5
    keys = ("step", "action", "q", "north", "east", "range_m", "found", "time_s", "belief_noise")
    assert [[s[k] for k in keys] for s in off["steps"]] == [[s[k] for k in keys] for s in on["steps"]]
    assert off["estimate_timing"]["decisions"] == 0 and on["estimate_timing"]["decisions"] == len(on["steps"])
