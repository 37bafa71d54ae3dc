"""The package installs as a package: the wheel holds the shipped missions and models, and `xdrone demo` from a
fresh virtual environment (the wheel installed, the dependencies reused, no repository on the path) flies them."""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
SKIP = shutil.ignore_patterns(".git", ".venv", "runs", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
                              ".hypothesis", "*.whl")


def build_wheel(tmp: Path) -> Path:
    """`pip wheel --no-deps` of a copy of the working tree (so the build leaves nothing in the checkout)."""
    src = tmp / "src"
    shutil.copytree(ROOT, src, symlinks=True, ignore=SKIP)
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                           "-w", str(tmp / "dist"), str(src)], capture_output=True, text=True, timeout=280)
    assert done.returncode == 0, done.stdout + done.stderr
    (wheel,) = (tmp / "dist").glob("xdrone-*.whl")
    return wheel


def fresh_venv(tmp: Path, wheel: Path) -> Path:
    """A virtual environment with only the wheel installed; the dependencies come from this interpreter's
    site-packages through a .pth line (appended after the venv's own, so the wheel's xdrone is the one found)."""
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  capture_output=True, text=True, check=True).stdout.strip())
    deps = [p for p in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *site.getsitepackages()}
            if Path(p).is_dir()]
    (purelib / "xdrone-test-deps.pth").write_text("\n".join(deps) + "\n")
    # JSBSim finds its data (engines, systems) only under the environment's own site-packages
    # (site.getsitepackages()), as a normal `pip install jsbsim` puts it: link the package there.
    import jsbsim

    (purelib / "jsbsim").symlink_to(Path(jsbsim.__file__).parent, target_is_directory=True)
    # pip installs into the venv's interpreter (`pip --python`), its console script `xdrone` included
    done = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
                           "-q", str(wheel)], capture_output=True, text=True, timeout=280)
    assert done.returncode == 0, done.stdout + done.stderr
    return venv


def test_wheel_holds_the_missions_and_models_and_a_mission_flies_from_it(tmp_path):
    wheel = build_wheel(tmp_path)
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = subprocess.run(["git", "ls-files", "mission_files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    assert len(shipped) > 20 and "mission_files/models/episodic-belief/model.zip" in shipped
    assert {f"xdrone/{p}" for p in shipped} <= names  # every tracked mission file and model is package data
    venv = fresh_venv(tmp_path, wheel)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    work = tmp_path / "elsewhere"  # no repository beside the working directory
    work.mkdir()
    where = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "import xdrone; from xdrone.commands.demo import mission_files; "
                            "print(xdrone.__file__); print(mission_files())"],
                           cwd=work, env=env, capture_output=True, text=True, timeout=60)
    assert where.returncode == 0, where.stderr
    package, missions = where.stdout.split()
    assert Path(package).is_relative_to(venv) and Path(missions).is_relative_to(venv)
    assert (Path(missions) / "models" / "episodic-belief" / "model.zip").is_file()
    # the demo's episodic mission from the installed package data (`xdrone demo` flies it from mission_files(), as
    # checked above, then the non-episodic one the same way)
    demo = subprocess.run([str(venv / "bin" / "xdrone"), "mission", str(Path(missions) / "demo-episodic.toml"),
                           "--no-console", "--out", str(work / "demo-episodic")],
                          cwd=work, env=env, capture_output=True, text=True, timeout=280)
    assert demo.returncode == 0, demo.stdout[-3000:] + demo.stderr[-3000:]
    report = json.loads((work / "demo-episodic" / "report.json").read_text())
    assert report["passed"] and report["finds"] == 1 and Path(report["model"]).is_relative_to(venv)
    assert (work / "demo-episodic" / "decisions.csv").is_file()
