"""What an operator meets at the command line: outputs that do not overwrite by surprise, one line for a wrong
--out, help that says every default, one name for the connection option, and a readable mission summary."""

from __future__ import annotations

import argparse

import pytest

from cli_support import one_line_error, run_in_process
from synthetic import write_log


@pytest.fixture
def tlog(tmp_path):
    return write_log(tmp_path / "flight.tlog", 6, with_station=True)


def test_replay_refuses_to_write_over_the_log_it_reads(tlog):
    before = tlog.read_bytes()
    for option in ("--csv", "--json"):
        one_line_error(run_in_process("replay", str(tlog), option, str(tlog)), option, "the log being read")
    one_line_error(run_in_process("replay", str(tlog), "--csv", str(tlog), "--force"), "the log being read")
    assert tlog.read_bytes() == before


def test_replay_overwrites_an_existing_output_only_with_force(tlog, tmp_path):
    out = tmp_path / "r.json"
    out.write_text("keep me")
    one_line_error(run_in_process("replay", str(tlog), "--json", str(out)), "already exists", "--force")
    assert out.read_text() == "keep me"
    res = run_in_process("replay", str(tlog), "--json", str(out), "--force")
    assert res.returncode == 0, res.stderr
    assert out.read_text().startswith("{")


def test_replay_refuses_a_missing_folder_and_creates_none(tlog, tmp_path):
    missing = tmp_path / "no" / "such"
    one_line_error(run_in_process("replay", str(tlog), "--csv", str(missing / "x.csv")), "does not exist")
    assert not (tmp_path / "no").exists()
    one_line_error(run_in_process("replay", str(tlog), "--csv", str(tmp_path / "a.csv"),
                                  "--json", str(tmp_path / "a.csv")), "two different files")


def test_replay_writes_new_outputs(tlog, tmp_path):
    res = run_in_process("replay", str(tlog), "--csv", str(tmp_path / "d.csv"), "--json", str(tmp_path / "d.json"))
    assert res.returncode == 0, res.stderr
    assert len((tmp_path / "d.csv").read_text().splitlines()) == 7  # header + 6 decisions


@pytest.mark.parametrize("command", [["demo"], ["mission", "mission_files/demo-episodic.toml"]])
def test_an_out_that_is_a_file_is_one_line(tmp_path, command):
    f = tmp_path / "file"
    f.write_text("")
    one_line_error(run_in_process(*command, "--out", str(f)), "--out", "is a file")


def test_mission_out_of_an_earlier_run_needs_force(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "session.tlog").write_bytes(b"an earlier flight")
    one_line_error(run_in_process("mission", "mission_files/demo-episodic.toml", "--out", str(out)),
                   "already holds a run", "session.tlog", "--force")
    # with --force the folder is accepted: the run goes on to the scenario (here a missing one, its own error)
    err = one_line_error(run_in_process("mission", str(tmp_path / "none.toml"), "--out", str(out), "--force"))
    assert "--out" not in err
    assert (out / "session.tlog").read_bytes() == b"an earlier flight"


def test_demo_out_of_an_earlier_demo_needs_force(tmp_path):
    (tmp_path / "demo-episodic").mkdir()
    (tmp_path / "demo-episodic" / "report.json").write_text("{}")
    one_line_error(run_in_process("demo", "--out", str(tmp_path)), "already holds a run", "--force")


def subparser(command: str) -> argparse.ArgumentParser:
    from xdrone.cli import build_parser

    parser = build_parser([command])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command]


@pytest.mark.parametrize("command", ["fly", "vehicle", "mission", "demo", "replay", "why"])
def test_every_option_says_its_default(command):
    missing = [a.option_strings[0] for a in subparser(command)._actions
               if a.option_strings and a.help != argparse.SUPPRESS and a.option_strings[0] != "-h"
               and "default" not in a.help and "required" not in a.help]
    assert missing == [], f"xdrone {command}: options whose help gives no default: {missing}"


def test_fly_help_gives_units_of_its_times():
    p = subparser("fly")
    helps = {a.option_strings[0]: a.help for a in p._actions if a.option_strings}
    for option in ("--settle", "--move-timeout", "--wall-timeout"):
        assert "seconds" in helps[option] and "default" in helps[option], helps[option]


@pytest.mark.parametrize("command, alias", [("fly", "--link"), ("vehicle", "--link"), ("mission", "--link"),
                                            ("relay", "--to")])
def test_one_name_for_the_connection_option(command, alias):
    p = subparser(command)
    action = next(a for a in p._actions if "--connect" in a.option_strings)
    assert action.option_strings[0] == "--connect" and alias in action.option_strings
    dest = action.dest
    # the alias fills the same option
    required = {"fly": ["--model", "m"], "mission": ["m.toml"], "relay": ["--listen", "udpin:127.0.0.1:8"]}
    with_alias = p.parse_args([alias, "udpout:127.0.0.1:9", *required.get(command, [])])
    assert "udpout:127.0.0.1:9" in str(getattr(with_alias, dest))


def test_why_takes_the_log_as_replay_does(tlog):
    from introspection.replay import replay_log

    e = replay_log(tlog).explanations[2]
    instead = next(a for a in ("left", "right", "forward", "backward")
                   if a != ("left", "right", "forward", "backward")[e.decision.action])
    step = str(e.decision.step)
    positional = run_in_process("why", str(tlog), "--step", step, "--instead", instead)
    option = run_in_process("why", "--log", str(tlog), "--step", step, "--instead", instead)
    assert positional.returncode == option.returncode == 0, positional.stderr + option.stderr
    assert positional.stdout == option.stdout and positional.stdout.startswith(f"Step {step}, why not {instead}?")
    one_line_error(run_in_process("why", "--step", step, "--instead", instead), "no log given")


def test_mission_checks_read_as_text_with_their_bounds():
    from xdrone.commands.mission import check_line

    assert check_line({"name": "found within steps", "expected": 60, "actual": 38, "passed": True}) == (
        "  [PASS] found within steps: at most 60 steps, got 38 (the find at step 37)")
    fence = check_line({"name": "never outside fence", "expected": "<= 0.25 m, no breach",
                        "actual": {"excursion_m": 0.0, "breaches": []}, "passed": True})
    assert fence == "  [PASS] never outside fence: <= 0.25 m, no breach, got excursion 0.0 m, breaches none"
    assert check_line({"name": "min finds", "expected": 2, "actual": 1, "passed": False}) == (
        "  [FAIL] min finds: at least 2, got 1")
    assert "{" not in check_line({"name": "x", "expected": True, "actual": {"a": 1, "b": [2]}, "passed": True})


def test_report_counts_found_steps_as_the_station_numbers_them():
    from xdrone.scenario.report import found_steps

    # the pilot's flight log: records in order, one per decision; a find on the 3rd and the 5th move
    flown = [{"step": k + 1, "found": k in (2, 4)} for k in range(6)]
    assert found_steps(flown) == [2, 4]


def test_fly_says_where_it_waits_for_a_heartbeat(tmp_path):
    from xdrone.scenario.processes import free_udp_port

    port = free_udp_port()  # nobody there: the vehicle stays silent
    res = run_in_process("fly", "--model", "mission_files/models/episodic-history", "--connect",
                         f"udpout:127.0.0.1:{port}", "--wall-timeout", "1")
    assert res.returncode != 0
    assert f"waiting for a heartbeat on udpout:127.0.0.1:{port} (up to 1 s) ..." in res.stdout.splitlines()
