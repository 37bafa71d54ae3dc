"""A mission whose model is not a trained agent is refused at validation (exit 2, one line)."""

from __future__ import annotations

import subprocess
import time
import zipfile
from pathlib import Path

import pytest

from xdrone.scenario.processes import XDRONE

MISSION = """
[mission]
name = "badmodel"
task = "episodic"
model = "model.zip"
[world]
mailboxes = [[10.5, 12.5]]
"""


def _text_file(p: Path) -> None:
    p.write_text("this is a text file, not a model\n")


def _other_zip(p: Path) -> None:
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("readme.txt", "a zip archive, but no Stable-Baselines3 model in it")


@pytest.mark.parametrize("make, message", [(_text_file, "not a zip archive"), (_other_zip, "could not be loaded")],
                         ids=["text-file", "other-zip"])
def test_bad_model_exits_2_with_one_line_before_any_process_starts(tmp_path, make, message):
    make(tmp_path / "model.zip")
    (tmp_path / "m.toml").write_text(MISSION)
    out = tmp_path / "out"
    t0 = time.monotonic()
    res = subprocess.run([*XDRONE, "mission", str(tmp_path / "m.toml"), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    err = res.stderr.strip()
    assert err.count("\n") == 0 and "mission.model" in err and message in err and str(tmp_path / "m.toml") in err
    assert "Traceback" not in res.stderr
    assert not out.exists(), "no process may start (the launcher creates the output folder first)"
    assert time.monotonic() - t0 < 60
