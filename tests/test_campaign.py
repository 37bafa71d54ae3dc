"""Flight campaigns here or on Ray (`xdrone.scenario.campaign`): the same flights, the same figures, one-line errors.

The Ray tests share one local Ray (2 CPUs, started once: its start-up is the slow part) and fly
two short missions per campaign, here and on Ray, comparing what the commands write.
"""

from __future__ import annotations

import json
import socket
import sys
from pathlib import Path

import pytest

from cli_support import one_line_error, run_in_process
from protocol.errors import XdroneError
from learner.dqn.model_io import load_agent
from xdrone.commands.evaluate import wind
from xdrone.scenario.campaign import check_cluster, run_units

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "mission_files" / "models"


def _closed_port() -> int:
    """A TCP port on 127.0.0.1 where nothing listens (bound, then closed)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _faults(*args: str, capsys) -> tuple[int, str]:
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import faults
    finally:
        sys.path.remove(str(ROOT / "bench"))
    try:
        code = faults.main(list(args))
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize("command", [["evaluate", "--model", str(MODELS / "episodic-belief"), "--flight", "1"],
                                     ["fidelity", "--model", str(MODELS / "episodic-belief"), "--flight", "1"]])
def test_bad_cluster_options_are_one_line(command):
    """--cluster foo, --address without --cluster ray, an address where no Ray answers: one line, exit 2, no flight."""
    one_line_error(run_in_process(*command, "--cluster", "foo"), "--cluster", "invalid choice: 'foo'")
    one_line_error(run_in_process(*command, "--address", "127.0.0.1:6379"), "--address needs --cluster ray")
    port = _closed_port()
    one_line_error(run_in_process(*command, "--cluster", "ray", "--address", f"127.0.0.1:{port}"),
                   "no Ray cluster answers at --address", str(port))
    one_line_error(run_in_process(*command, "--cluster", "ray", "--address", "nowhere"), "HOST:PORT")


def test_ray_missing_is_one_line(monkeypatch):
    """A machine without the extra: the install line, before anything flies."""
    monkeypatch.setitem(sys.modules, "ray", None)  # the import fails as it would without Ray
    one_line_error(run_in_process("evaluate", "--model", str(MODELS / "episodic-belief"), "--flight", "1",
                                  "--cluster", "ray"), "pip install -e .[ray]")


def test_the_grid_audit_refuses_a_cluster():
    """The grid audit runs in one process: a cluster option there says so."""
    one_line_error(run_in_process("fidelity", "--model", str(MODELS / "episodic-belief"), "--cluster", "ray"),
                   "add --flight N")


def test_the_fault_runner_refuses_bad_cluster_options(capsys):
    code, err = _faults("--cluster", "foo", "links", capsys=capsys)
    assert code == 2 and "invalid choice: 'foo'" in err and err.strip().count("\n") == 0
    code, err = _faults("--address", "10.0.0.1:6379", "links", capsys=capsys)
    assert code == 2 and "--address needs --cluster ray" in err and err.strip().count("\n") == 0
    code, err = _faults("--cluster", "ray", "--address", f"127.0.0.1:{_closed_port()}", "links", capsys=capsys)
    assert code == 2 and "no Ray cluster answers" in err and err.strip().count("\n") == 0


def test_check_cluster_names_the_problem():
    with pytest.raises(XdroneError, match="--cluster must be one of local, ray"):
        check_cluster("foo", None)
    check_cluster("local", None)  # the default asks nothing of Ray


def test_local_units_run_in_order():
    assert list(run_units(wind, [("8,3",), ("0,1",)], show_progress=False)) == [(8.0, 3.0), (0.0, 1.0)]


@pytest.mark.slow
def test_ray_units_come_back_in_order(local_ray):
    """Submitted at once, yielded in the order asked, the caller's Ray left running; a task's error is one line."""
    asked = [("8,3",), ("0,0",), ("12.5,1",)]
    assert list(run_units(wind, asked, "ray", show_progress=False)) == [(8.0, 3.0), (0.0, 0.0), (12.5, 1.0)]
    with pytest.raises(XdroneError, match="^--wind must be two numbers S,G in m/s .*, got 'x'$"):
        list(run_units(wind, [("1,1",), ("x",)], "ray", show_progress=False))
    assert local_ray.is_initialized()


UNREPEATED = ("lockstep", "estimate_timing", "delivery")
"""A flight log's wall-clock bookkeeping (grants resent, seconds spent per estimate, delivery waits): it differs
between two runs of one seeded mission one after another here too. Everything the flight did is compared."""


def _without_timing(doc: dict) -> dict:
    return {k: v for k, v in doc.items() if k not in UNREPEATED}


@pytest.mark.slow
def test_flight_fidelity_on_ray_equals_the_local_run(tmp_path, local_ray):
    """Two budgeted flights at 0.5 m range noise: fidelity.json and every flight's log are the local run's."""
    from xdrone.scenario.flight_fidelity import FlightSettings, fly_audit

    agent = load_agent(MODELS / "episodic-belief")
    settings = FlightSettings(2, seed=5, range_noise=0.5, step_budget=8)
    docs = {}
    for cluster in ("local", "ray"):
        fly_audit(agent.path, agent.task, agent.obs_mode, agent.model, settings, tmp_path / cluster,
                  say=lambda _: None, cluster=cluster, show_progress=False)
        docs[cluster] = json.loads((tmp_path / cluster / "fidelity.json").read_text())
    assert docs["ray"] == docs["local"]
    assert [f["error"] for f in docs["ray"]["flights"]] == ["", ""] and docs["ray"]["decisions"] == 16
    for i in range(2):
        logs = [json.loads((tmp_path / c / f"flight-{i:03d}" / "flight.json").read_text()) for c in ("local", "ray")]
        assert _without_timing(logs[0]) == _without_timing(logs[1])
        assert (tmp_path / "ray" / f"flight-{i:03d}" / "session.tlog").stat().st_size > 10_000
        assert (tmp_path / "ray" / f"flight-{i:03d}" / "mission.toml").read_text() == \
            (tmp_path / "local" / f"flight-{i:03d}" / "mission.toml").read_text()


@pytest.mark.slow
def test_flight_evaluation_on_ray_writes_the_local_layout(tmp_path, local_ray):
    """Two short non-episodic flights on Ray: the missions the local run would fly, every flight's files back in its
    folder, the records those files give (the flights' equality with the local run is the fidelity test's)."""
    from flightsim.world import WorldConfig
    from introspection.explainer import Explainer
    from introspection.replay import replay_log
    from learner.experiments.flight_evaluation import flight_record
    from xdrone.commands.evaluate import fly
    from xdrone.scenario.flight_fidelity import FlightSettings, plan

    agent = load_agent(MODELS / "non-episodic-history")
    records = fly(agent, 2, 0.5, (0.0, 0.0), 3, 8, tmp_path, "ray", show_progress=False)
    planned = plan(agent.task, agent.path, FlightSettings(2, 3, 0.5), tmp_path, "evaluate", 8)
    for rec, p in zip(records, planned):
        folder = p.mission.folder
        assert (folder / "mission.toml").read_text() == p.mission.toml and "steps = 8" in p.mission.toml
        expl = replay_log(folder / "session.tlog", Explainer()).explanations
        log = json.loads((folder / "flight.json").read_text())
        assert len(expl) == rec["moves"] == len(log["steps"]) == 8 and rec["error"] == ""
        assert rec == flight_record(rec["flight"], agent.task, p.start, p.mailboxes, log,
                                    WorldConfig(respawn=True), expl)
        assert (folder / "vehicle.log").exists() and (folder / "pilot.log").exists()


@pytest.mark.slow
def test_a_mission_whose_port_was_taken_is_flown_again(tmp_path, monkeypatch):
    """Two missions starting side by side: the second takes a port the first picked before its vehicle bound it.
    That vehicle cannot open its link and exits before anything flies; the mission is flown again on free ports."""
    from xdrone.scenario import launcher
    from xdrone.scenario.campaign import Mission, fly_here
    from xdrone.scenario.flight_fidelity import FlightSettings, plan

    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))  # a neighbour's client socket, bound without SO_REUSEADDR
    picks = []
    real = launcher.free_udp_ports

    def first_pick_taken(n: int, host: str = "127.0.0.1") -> list[int]:
        ports = real(n, host)
        if not picks:
            ports[0] = taken.getsockname()[1]
        picks.append(ports)
        return ports

    monkeypatch.setattr(launcher, "free_udp_ports", first_pick_taken)
    agent = load_agent(MODELS / "non-episodic-history")
    (p,) = plan(agent.task, agent.path, FlightSettings(1, seed=2), tmp_path, "retry", steps=3)
    try:
        flown = fly_here(Mission(p.mission.toml, tmp_path / "flight", p.mission.model))
    finally:
        taken.close()
    assert len(picks) == 2 and picks[1][0] != picks[0][0]
    assert flown.pilot_code == 0 and flown.child_failure == ""
    assert len(json.loads(flown.flight_log.read_text())["steps"]) == 3
