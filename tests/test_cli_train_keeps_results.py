"""Issue 9, defect 5: training never overwrites results without --force; a file where a folder is expected is one line."""

from __future__ import annotations

import subprocess
import sys

import pytest

XDRONE = [sys.executable, "-m", "xdrone.cli"]


def xdrone(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([*XDRONE, *args], capture_output=True, text=True, timeout=timeout)


def one_line_error(res: subprocess.CompletedProcess, *words: str) -> None:
    assert res.returncode == 2, res.stdout + res.stderr
    err = res.stderr.strip()
    assert err.count("\n") == 0 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in err, err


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
