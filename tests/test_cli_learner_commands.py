"""The learner's commands (train, reproduce, explain): exit codes on bad input, and a small real training run end to end."""

import json
import subprocess
from pathlib import Path

import pytest

from cli_support import one_line_error, run_in_process as run  # trainings, one bad model: real processes
from xdrone.scenario.processes import XDRONE

MODELS = Path(__file__).resolve().parents[1] / "mission_files" / "models"


def run_process(*args, timeout=240):
    """`xdrone ARGS` as a real process: its exit code and output."""
    return subprocess.run([*XDRONE, *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("args, message", [
    (["train", "--task", "continuous"], "unknown task"),
    (["train", "--obs", "pixels"], "unknown observation mode"),
    (["reproduce", "--obs", "paper,pixels"], "unknown observation mode"),
    (["reproduce", "--jobs", "0"], "--jobs"),
    (["train", "--dqn", "gama=0.9"], "unknown DQN setting 'gama'"),
    (["train", "--dqn", "gamma=1.5"], "--dqn gamma=1.5: expected a number in [0, 1]"),
    (["train", "--dqn", "net_arch=128,x"], "--dqn net_arch=128,x"),
    (["train", "--dqn", "batch_size"], "expected KEY=VALUE"),
    (["train", "--dqn", "train_freq=2.5"], "--dqn train_freq=2.5: expected a whole number"),
    (["train", "--lr", "-1"], "--lr must be a number > 0"),
    (["explain", "--model", "/nonexistent/model.zip", "--x", "1", "--y", "1", "--distance", "3"], "does not exist"),
])
def test_bad_arguments_give_one_line_and_exit_2(args, message):
    one_line_error(run(*args), message)


def test_corrupt_model_file(tmp_path):
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"PK\x03\x04 this is not really a zip")
    res = run_process("explain", "--model", str(bad), "--x", "1", "--y", "1", "--distance", "3")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert str(bad) in res.stderr
    truncated = tmp_path / "trunc.zip"
    import zipfile
    with zipfile.ZipFile(truncated, "w") as z:
        z.writestr("data", "{}")
    res = run("explain", "--model", str(truncated), "--x", "1", "--y", "1", "--distance", "3")
    assert res.returncode == 2 and "could not be loaded" in res.stderr and "Traceback" not in res.stderr


def test_explain_rejects_out_of_square_cell(tmp_path):
    res = run("explain", "--model", str(tmp_path), "--x", "40", "--y", "1", "--distance", "3")
    assert res.returncode == 2 and "cell indices" in res.stderr


@pytest.mark.parametrize("delta", ["11", "-11", "0.5", "1e0", "left"])
def test_explain_delta_is_whole_decimetres_within_one_move(delta):
    res = run("explain", "--model", "/nonexistent/model.zip", "--x", "1", "--y", "1", "--distance", "3",
              f"--delta={delta}")
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert res.returncode == 2 and len(lines) == 1 and "Traceback" not in res.stderr
    assert "--delta" in lines[0] and "decimetres" in lines[0] and "-10..10" in lines[0] and repr(delta) in lines[0]


def test_explain_delta_counts_decimetres_like_the_observation(capsys):
    from xdrone.cli import main  # in this process: three subprocesses cost 15 s of imports

    model = MODELS / "episodic-history"
    outputs = {}
    for delta in ("-10", "3", "10"):
        code = main(["explain", "--model", str(model), "--x", "20", "--y", "20", "--distance", "10",
                     "--delta", delta, "--prev", "forward"])
        out = capsys.readouterr()
        assert code == 0, out.err
        assert f"last range change {int(delta):+d} dm, previous action forward" in out.out
        outputs[delta] = [line for line in out.out.splitlines() if " Q = " in line]
    # 1 m closer (-10 dm) and 1 m further (+10 dm) are different states with different Q-values.
    assert outputs["-10"] != outputs["10"] and outputs["3"] not in (outputs["-10"], outputs["10"])


@pytest.mark.slow
def test_small_reproduction_writes_logs_results_and_figures(tmp_path):
    out = tmp_path / "rep"
    res = run_process("reproduce", "--steps", "2000", "--seeds", "0,1", "--obs", "history", "--jobs", "2",
                      "--eval-episodes", "10", "--out", str(out), timeout=280)
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "results.json").read_text())
    ep = summary["modes"]["history"]["episodic"]
    assert set(ep["probes"]) == {"bottom_right"}
    assert set(summary["modes"]["history"]["non-episodic"]["probes"]) == {"top_left", "bottom_right"}
    for acts in ep["probes"].values():
        for stats in acts.values():
            assert 0.0 <= stats["mean"] <= 1.0 and stats["std"] >= 0.0
    assert [a["seed"] for a in ep["agents"]] == [0, 1]
    assert all(0.0 <= a["success_rate"] <= 1.0 and a["episodes"] == 10 for a in ep["agents"])
    for task in ("episodic", "non-episodic"):
        log = out / "history" / task / "seed0" / "problog.csv"
        rows = log.read_text().splitlines()
        assert rows[0].startswith("step,episode,probe,q_left") and len(rows) > 2
        assert (out / "history" / task / "seed1" / "model.zip").exists()
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figs == ["history-episodic-bottom_right.png", "history-fidelity.png", "history-non-episodic-bottom_right.png",
                    "history-non-episodic-top_left.png"]
    # every agent is audited: the estimators' mean scores per task, the default beating the paper's method
    fid = json.loads((out / "results.json").read_text())["fidelity"]["history"]
    for task in ("episodic", "non-episodic"):
        assert fid[task]["agents"] == 2
        assert fid[task]["methods"]["rollout"]["brier"] < fid[task]["methods"]["paper"]["brier"]
    assert all((out / "figures" / f).stat().st_size > 10_000 for f in figs)
    assert "I moved" in res.stdout and "success probability" in res.stdout


@pytest.mark.slow
def test_train_then_explain(tmp_path):
    out = tmp_path / "agent"
    res = run_process("train", "--task", "non-episodic", "--obs", "paper", "--steps", "1500", "--seed", "3",
              "--eval-episodes", "5", "--out", str(out))
    assert res.returncode == 0, res.stderr
    meta = json.loads((out / "train.json").read_text())
    assert meta["task"] == "non-episodic" and meta["total_timesteps"] == 1500
    res = run("explain", "--model", str(out / "model.zip"), "--x", "37", "--y", "2", "--distance", "28")
    assert res.returncode == 0, res.stderr
    assert res.stdout.count(" P = ") == 4 and "I moved" in res.stdout
    assert "non-episodic" in res.stdout


def test_dqn_options_become_settings_and_the_recorded_command():
    from learner.dqn.config import learning_starts_for
    from learner.dqn.options import option_args, parse_pairs, settings_from

    values = parse_pairs(["net_arch=128,128", "gamma=0.95", "target_update_interval=2000", "learning_starts=500"])
    settings = settings_from({**values, "learning_rate": 3e-4})
    assert settings.learning_rate == 3e-4 and settings.extra["net_arch"] == [128, 128]
    kwargs = settings.dqn_kwargs()
    assert kwargs["policy_kwargs"] == {"net_arch": [128, 128]} and "net_arch" not in kwargs
    assert kwargs["gamma"] == 0.95 and kwargs["target_update_interval"] == 2000
    # An explicit learning start is absolute; otherwise the paper's proportion of the run.
    assert learning_starts_for(settings, 100_000) == 500
    assert learning_starts_for(settings_from({}), 3500) == 975
    args = option_args(settings)
    assert args[:2] == ["--lr", "0.0003"] and "net_arch=128,128" in args and "gamma=0.95" in args
    # A sweep's TOML values (numbers, lists) go through the same checks.
    assert settings_from({"net_arch": [32, 32], "batch_size": 64}).extra == {"net_arch": [32, 32], "batch_size": 64}
    with pytest.raises(ValueError, match="batch_size=0"):
        settings_from({"batch_size": 0})


@pytest.mark.slow
def test_train_with_dqn_options_records_a_command_that_remakes_the_model(tmp_path):
    out = tmp_path / "agent"
    opts = ["--task", "non-episodic", "--obs", "history", "--steps", "800", "--seed", "2", "--reward", "non-episodic-away",
            "--lr", "5e-4", "--dqn", "net_arch=32,16", "--dqn", "gamma=0.9", "--dqn", "learning_starts=200"]
    res = run_process("train", *opts, "--eval-episodes", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    meta = json.loads((out / "train.json").read_text())
    assert meta["reward"] == "non-episodic-away" and meta["learning_starts"] == 200
    assert meta["settings"]["learning_rate"] == 5e-4 and meta["settings"]["extra"]["net_arch"] == [32, 16]
    from stable_baselines3 import DQN

    model = DQN.load(out / "model.zip", device="cpu")
    assert [m.out_features for m in model.q_net.q_net if hasattr(m, "out_features")] == [32, 16, 4]
    assert model.gamma == 0.9 and model.learning_rate == 5e-4
    # The recorded command, read by the command's own parser, trains the same network again
    # (in this process: the evaluation and audit the CLI adds are not needed to compare).
    import argparse
    import shlex

    import torch

    from learner.dqn.train import train_agent
    from xdrone.commands import train as cmd

    command = shlex.split(meta["command"])
    assert command[:2] == ["xdrone", "train"]
    parser = argparse.ArgumentParser()
    cmd.add_arguments(parser)
    args = parser.parse_args(command[2:])
    again = train_agent(args.task, args.obs, args.seed, tmp_path / "again", cmd.dqn_settings(args.lr, args.dqn),
                        args.steps, reward=args.reward)
    remade = DQN.load(again.model_path, device="cpu")
    assert all(torch.equal(a, b) for a, b in zip(model.policy.state_dict().values(), remade.policy.state_dict().values()))
    assert again.qlog_path.read_bytes() == (out / "qlog.csv").read_bytes()


@pytest.mark.parametrize("method", ["rollout", "paper", "memory"])
def test_explain_takes_the_estimator(method):
    """`xdrone explain --method` shows that estimator's numbers; the rollout adds expected steps."""
    res = run("explain", "--model", str(MODELS / "non-episodic-history"), "--x", "5", "--y", "30",
              "--distance", "12", "--method", method)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count(" P = ") == 4 and "I moved" in res.stdout
    assert ("normalised over" in res.stdout) == (method == "paper")
    assert (f"estimated by the {method} method" in res.stdout) == (method != "paper")


def test_explain_rejects_a_step_past_the_limit():
    """A step the episodic task never reaches is named, one line, exit 2."""
    res = run("explain", "--model", str(MODELS / "episodic-history"), "--x", "5", "--y", "5", "--distance", "3",
              "--step", "150")
    assert res.returncode == 2 and "--step must lie in 0..149" in res.stderr and "Traceback" not in res.stderr
