"""`xdrone train` never overwrites results without --force; a file where a folder is expected is one line."""

from __future__ import annotations

import subprocess

import pytest

from cli_support import XDRONE, one_line_error


def xdrone(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """`xdrone ARGS` as a real process: these runs train, or are refused before training starts."""
    return subprocess.run([*XDRONE, *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("name", ["model.zip", "qlog.csv", "problog.csv", "train.json"])
def test_train_refuses_a_folder_with_results_in_it(tmp_path, name):
    (tmp_path / name).write_text("earlier results")
    res = xdrone("train", "--steps", "100", "--eval-episodes", "1", "--out", str(tmp_path))
    one_line_error(res, str(tmp_path), name, "--force")
    assert (tmp_path / name).read_text() == "earlier results"


def test_train_force_overwrites(tmp_path):
    (tmp_path / "model.zip").write_text("earlier results")
    res = xdrone("train", "--steps", "100", "--eval-episodes", "1", "--out", str(tmp_path), "--force", timeout=240)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "model.zip").read_bytes()[:2] == b"PK" and "nan" not in res.stdout


@pytest.mark.parametrize("command", ["train", "reproduce"])
@pytest.mark.parametrize("where", ["file", "under-file"])
def test_out_file_is_one_line(tmp_path, command, where):
    f = tmp_path / "results.txt"
    f.write_text("not a folder")
    out = f if where == "file" else f / "sub"
    res = xdrone(command, "--steps", "100", "--eval-episodes", "1", "--out", str(out))
    one_line_error(res, str(f), "is a file")
    assert f.read_text() == "not a folder"
