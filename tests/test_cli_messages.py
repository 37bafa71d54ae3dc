"""Command-line messages that say what is wrong, help for every option, --version, a --help that says what xdrone does."""

from __future__ import annotations

import re

import pytest

from cli_support import one_line_error, run_in_process
from xdrone import __version__
from xdrone.cli import build_parser


def xdrone(*args: str):
    """`xdrone ARGS` in this process: each case here is refused (or answered) before anything starts."""
    return run_in_process(*args)


def test_replay_of_a_folder_says_it_is_a_folder(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "session.tlog").write_bytes(b"")
    err = one_line_error(xdrone("replay", str(tmp_path / "run")), "is a folder", "session.tlog")
    assert "no such" not in err


def test_bad_link_names_the_connection_string():
    err = one_line_error(xdrone("vehicle", "--link", "bogus:thing", "--duration", "1"), "'bogus:thing'")
    assert "connection string" in err


@pytest.mark.parametrize("text", ["inf", "Infinity", "+inf"])
def test_infinite_speedup_is_refused_with_a_reason(text):
    one_line_error(xdrone("vehicle", "--speedup", text, "--duration", "1"), "--speedup", "'max'")


def test_version():
    res = xdrone("--version")
    assert res.returncode == 0 and res.stdout.strip() == f"xdrone {__version__}"


def test_help_says_what_the_program_does():
    res = xdrone("--help")
    assert res.returncode == 0
    text = " ".join(res.stdout.split())
    for words in ("drone autopilot", "mailbox", "explains each decision", "MAVLink", "xdrone demo"):
        assert words in text
    assert "module under xdrone/commands" not in text  # the code layout is for the docstring, not the user


@pytest.mark.parametrize("command", ["train", "reproduce", "fly", "vehicle", "mission", "demo", "replay"])
def test_every_option_has_help(command):
    parser = build_parser([command])
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    missing = [a.option_strings[0] for a in sub._actions
               if a.option_strings and a.help is None and a.dest != "help"]
    assert not missing, f"{command}: options without help: {missing}"
    assert all(re.search(r"\w", a.help or "x") for a in sub._actions)
