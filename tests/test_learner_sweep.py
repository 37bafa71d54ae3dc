"""`xdrone sweep` and `xdrone reproduce --cluster ray`: the grid, its checks, and Ray equal to the local run.

One local Ray (2 CPUs) serves every Ray test of the module: its start-up is the slow part.
The runs are tiny (a few hundred steps): what is compared is that the same seeds give the same
agents, files and numbers on Ray as in our own process pool.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch
from stable_baselines3 import DQN

from learner.experiments.sweep_config import parse_sweep

TINY = {"sweep": {"tasks": ["non-episodic"], "obs": ["paper"], "seeds": [3], "steps": 400, "eval_episodes": 3,
                  "settings": [{"name": "paper"}, {"name": "g9-32", "gamma": 0.9, "net_arch": [32, 32]}]}}


def _same_agent(a: Path, b: Path) -> None:
    assert (a / "qlog.csv").read_bytes() == (b / "qlog.csv").read_bytes()
    assert (a / "problog.csv").read_bytes() == (b / "problog.csv").read_bytes()
    ma, mb = DQN.load(a / "model.zip", device="cpu"), DQN.load(b / "model.zip", device="cpu")
    assert all(torch.equal(x, y) for x, y in zip(ma.policy.state_dict().values(), mb.policy.state_dict().values()))


@pytest.mark.slow
def test_a_sweep_on_ray_equals_the_local_sweep(tmp_path, local_ray):
    from learner.experiments.sweep import run_sweep
    from learner.dqn.tensorboard_log import read_scalars

    cfg = parse_sweep(TINY)
    local = run_sweep(cfg, tmp_path / "local", "local", n_jobs=2, show_progress=False)
    on_ray = run_sweep(cfg, tmp_path / "ray", "ray", tensorboard=tmp_path / "tb", show_progress=False)
    strip = [{k: v for k, v in r.items() if k != "out"} for r in local["agents"]]
    assert strip == [{k: v for k, v in r.items() if k != "out"} for r in on_ray["agents"]]
    assert local["summary"] == on_ray["summary"] and len(local["agents"]) == 2
    for name in ("paper", "g9-32"):
        _same_agent(tmp_path / "local" / name / "paper" / "non-episodic" / "seed3",
                    tmp_path / "ray" / name / "paper" / "non-episodic" / "seed3")
    assert (tmp_path / "ray" / "sweep.md").read_text() == (tmp_path / "local" / "sweep.md").read_text()
    assert (tmp_path / "ray" / "sweep.png").stat().st_size > 5_000
    assert "finds_per_1000" in (tmp_path / "ray" / "sweep.csv").read_text().splitlines()[0]
    # The TensorBoard runs came back from the Ray workers, one per agent, named by setting.
    runs = sorted(p.name for p in (tmp_path / "tb").iterdir())
    assert runs == ["non-episodic-paper-seed3-g9-32", "non-episodic-paper-seed3-paper"]
    tags = read_scalars(tmp_path / "tb" / runs[0])
    assert {"eval/finds_per_1000", "eval/success_rate", "probe/top_left/P_right"} <= set(tags)


@pytest.mark.slow
def test_reproduce_on_ray_equals_the_local_run(tmp_path, local_ray):
    from xdrone.commands.reproduce import reproduce

    args = dict(seeds=[1], modes=["history"], steps=300, jobs=2, eval_episodes=3, quiet=True)
    local = reproduce(tmp_path / "local", **args)
    on_ray = reproduce(tmp_path / "ray", cluster="ray", **args)
    assert local["modes"] == on_ray["modes"] and local["fidelity"] == on_ray["fidelity"]
    assert on_ray["protocol"]["cluster"] == "ray"
    for task in ("episodic", "non-episodic"):
        _same_agent(tmp_path / "local" / "history" / task / "seed1", tmp_path / "ray" / "history" / task / "seed1")
    assert len(on_ray["figures"]) == 4


@pytest.mark.parametrize("change, message", [
    ({"taks": ["episodic"]}, "[sweep] unknown field 'taks'"),
    ({"tasks": ["continuous"]}, "[sweep] tasks: unknown 'continuous'"),
    ({"obs": "paper"}, "[sweep] obs: expected a non-empty list"),
    ({"seeds": [0, -1]}, "[sweep] seeds: expected a whole number >= 0, got -1"),
    ({"steps": 50}, "[sweep] steps: expected a whole number >= 100"),
    ({"trainer": "ppo"}, "[sweep] trainer"),
    ({"settings": [{"name": "a", "gama": 0.9}]}, "[[sweep.settings]] 'a': unknown DQN setting 'gama'"),
    ({"settings": [{"name": "a", "gamma": 2}]}, "[[sweep.settings]] 'a' gamma=2: expected a number in [0, 1]"),
    ({"settings": [{"name": "a"}, {"name": "a"}]}, "'a': the name is used twice"),
    ({"settings": [{"name": "a b"}]}, "#1: name"),
    ({"tasks": ["episodic", "non-episodic"], "settings": [{"name": "a", "reward": "non-episodic-away"}]},
     "reward 'non-episodic-away' is for the non-episodic task"),
])
def test_bad_sweep_fields_are_named(change, message):
    with pytest.raises(ValueError) as err:
        parse_sweep({"sweep": {**TINY["sweep"], **change}}, "s.toml")
    assert message in str(err.value) and str(err.value).startswith("s.toml:")


def test_the_grid_has_one_job_per_setting_mode_task_and_seed(tmp_path):
    from learner.experiments.sweep_config import sweep_jobs

    cfg = parse_sweep({"sweep": {"tasks": ["episodic", "non-episodic"], "obs": ["paper", "history"], "seeds": [0, 1, 2],
                                 "settings": [{"name": "p"}, {"name": "lr", "learning_rate": 3e-4}]}})
    jobs = sweep_jobs(cfg, tmp_path, tensorboard=tmp_path / "tb")
    assert len(jobs) == 2 * 2 * 2 * 3 and len({j.out for j in jobs}) == len(jobs)
    lr = [j for j in jobs if j.out.parts[-4] == "lr"]
    assert all(j.settings.learning_rate == 3e-4 for j in lr) and len(lr) == 12
    assert lr[0].tensorboard == tmp_path / "tb" / "episodic-paper-seed0-lr"


def _cli(*args, block_ray=False, timeout=120):
    code = "import sys\n"
    if block_ray:  # Ray missing, as on a machine without the extra (the import fails as it would)
        code += "sys.modules['ray'] = None\n"
    code += "from xdrone.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=timeout)


def test_sweep_cli_errors_are_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\ntasks = ["episodic"]\n[[sweep.settings]]\nname = "x"\nbatch_size = 0\n')
    good = tmp_path / "good.toml"
    good.write_text('[sweep]\ntasks = ["episodic"]\nsteps = 100\n')
    # (A missing file, --address without --cluster ray: the same one-line path, checked in-process below.)
    for args, block, message in (([str(bad)], False, "[[sweep.settings]] 'x' batch_size=0"),
                                 ([str(good), "--cluster", "ray"], True, "pip install -e .[ray]"),
                                 (["reproduce", "--cluster", "ray"], True, "pip install -e .[ray]")):
        argv = args if args[0] == "reproduce" else ["sweep", *args]
        res = _cli(*argv, block_ray=block)
        lines = [line for line in res.stderr.splitlines() if line.strip()]
        assert res.returncode == 2 and len(lines) == 1 and message in lines[0], res.stderr
        assert "Traceback" not in res.stderr


def test_sweep_command_refuses_a_missing_file_and_a_lone_address(tmp_path):
    import argparse

    from protocol.errors import XdroneError
    from xdrone.commands import sweep as cmd

    parser = argparse.ArgumentParser()
    cmd.add_arguments(parser)
    good = tmp_path / "good.toml"
    good.write_text('[sweep]\ntasks = ["episodic"]\nsteps = 100\n')
    for argv, message in (([str(tmp_path / "none.toml")], "does not exist"),
                          ([str(good), "--address", "10.0.0.1:6379"], "--address needs --cluster ray"),
                          ([str(good), "--jobs", "0"], "--jobs must be at least 1")):
        with pytest.raises(XdroneError, match=message.replace(".", r"\.")):
            cmd.run(parser.parse_args(argv))
