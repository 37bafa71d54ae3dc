"""`xdrone train --range-noise/--move-failure` and the sweep keys: parsed, checked in one line, handed to the env."""

from __future__ import annotations

import json
import subprocess

import pytest

from cli_support import XDRONE, one_line_error
from learner.dqn.options import noise_from, parse_span
from learner.experiments.sweep_config import parse_sweep


def xdrone(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([*XDRONE, *args], capture_output=True, text=True, timeout=timeout)


def test_levels_and_ranges_parse():
    assert parse_span("0:1.5", "--range-noise") == (0.0, 1.5)
    assert parse_span("0.5", "--range-noise") == (0.5, 0.5)
    assert parse_span([0, 0.1], "move_failure", top=1.0) == (0.0, 0.1)
    assert noise_from(None, None) is None
    n = noise_from("0:1.5", "0:0.1")
    assert (n.range_noise, n.move_failure) == ((0.0, 1.5), (0.0, 0.1))
    assert noise_from("1", None).move_failure == (0.0, 0.0)


@pytest.mark.parametrize("flag,value,words", [("--range-noise", "2:1", ["--range-noise 2:1", "LOW <= HIGH"]),
                                              ("--range-noise", "-1", ["--range-noise -1"]),
                                              ("--range-noise", "a", ["--range-noise a"]),
                                              ("--range-noise", "1:2:3", ["--range-noise 1:2:3"]),
                                              ("--move-failure", "0:1.5", ["--move-failure 0:1.5", "<= 1"])])
def test_bad_ranges_are_one_line(tmp_path, flag, value, words):
    res = xdrone("train", "--steps", "100", "--eval-episodes", "1", "--out", str(tmp_path / "o"), f"{flag}={value}")
    one_line_error(res, *words)
    assert not (tmp_path / "o" / "model.zip").exists()


def test_sweep_keys_parse_and_reach_the_jobs(tmp_path):
    from learner.experiments.sweep_config import sweep_jobs

    doc = {"sweep": {"tasks": ["episodic"], "obs": ["belief"], "seeds": [0, 1],
                     "settings": [{"name": "dr", "range_noise": "0:1.5", "move_failure": [0, 0.1]},
                                  {"name": "exact"}]}}
    jobs = sweep_jobs(parse_sweep(doc), tmp_path)
    assert [j.noise.range_noise if j.noise else None for j in jobs] == [(0.0, 1.5), (0.0, 1.5), None, None]
    with pytest.raises(ValueError, match=r"'dr': range_noise 2:1"):
        parse_sweep({"sweep": {"settings": [{"name": "dr", "range_noise": "2:1"}]}})
    with pytest.raises(ValueError, match="need trainer"):
        parse_sweep({"sweep": {"trainer": "sb3", "settings": [{"name": "dr", "range_noise": 1.0}]}})


@pytest.mark.parametrize("trainer", ["batched", "sb3"])
def test_train_with_noise_records_it_and_the_command_remakes_it(tmp_path, trainer):
    """The run's train.json holds the noise and the command that gives it (both trainers)."""
    out = tmp_path / "run"
    res = xdrone("train", "--task", "episodic", "--obs", "history", "--steps", "300", "--eval-episodes", "2",
                 "--range-noise", "0:1.5", "--move-failure", "0.05", "--trainer", trainer, "--out", str(out))
    assert res.returncode == 0, res.stderr
    meta = json.loads((out / "train.json").read_text())
    assert meta["noise"] == {"range_noise": [0.0, 1.5], "move_failure": [0.05, 0.05]}
    assert "--range-noise 0:1.5 --move-failure 0.05" in meta["command"]
