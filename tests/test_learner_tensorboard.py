"""--tensorboard DIR: event files tensorboard reads, SB3's tags from both trainers, ours beside them."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from learner.experiments.reproduce import Job, run_job
from learner.dqn.tensorboard_log import read_scalars, run_name

STEPS = 1200  # learning from step 334; 8 episodes of 150 steps: SB3 writes after the 4th and the 8th
SB3_TAGS = {"rollout/ep_rew_mean", "rollout/ep_len_mean", "rollout/exploration_rate", "train/loss",
            "train/learning_rate"}


@pytest.mark.slow
def test_both_trainers_write_sb3s_scalars_and_ours(tmp_path):
    from learner.experiments.batched_reproduce import run_chunk

    board = tmp_path / "tb"
    ep = Job("episodic", "history", 2, tmp_path / "b-ep", STEPS, tensorboard=board / "b-ep")
    ne = Job("non-episodic", "paper", 2, tmp_path / "b-ne", 2000, tensorboard=board / "b-ne")
    plain = Job("episodic", "history", 2, tmp_path / "b-plain", STEPS)
    run_chunk([ep, plain], eval_episodes=3)
    run_chunk([ne], eval_episodes=3)
    run_job(Job("episodic", "history", 2, tmp_path / "s-ep", STEPS, tensorboard=board / "s-ep"), eval_episodes=3)
    batched, sb3 = read_scalars(board / "b-ep"), read_scalars(board / "s-ep")
    assert SB3_TAGS <= set(sb3) and SB3_TAGS <= set(batched)
    # The batched trainer writes SB3's tags at SB3's steps with SB3's values (float noise apart).
    for tag in SB3_TAGS:
        assert [s for s, _ in batched[tag]] == [s for s, _ in sb3[tag]] == [600, 1200], tag
        assert np.allclose([v for _, v in batched[tag]], [v for _, v in sb3[tag]], rtol=1e-4, atol=1e-4), tag
    ours = {"rollout/finds_per_1000", "eval/success_rate", "probe/bottom_right/P_left", "probe/top_left/P_forward"}
    assert ours <= set(batched) and ours <= set(sb3)
    p = [v for _, v in batched["probe/bottom_right/P_left"]]
    assert len(p) >= 5 and all(0 <= v <= 1 for v in p)
    # Non-episodic: no episodes, so a write every 1000 steps, and the greedy finds per 1000 steps.
    tags = read_scalars(board / "b-ne")
    assert [s for s, _ in tags["train/loss"]] == [1000, 2000] and "eval/finds_per_1000" in tags
    assert "rollout/ep_rew_mean" not in tags
    # Curves are read-only: the agent trained beside one without a run is the same agent.
    assert (tmp_path / "b-ep" / "qlog.csv").read_bytes() == (tmp_path / "b-plain" / "qlog.csv").read_bytes()


def test_run_names_compare_seeds_and_settings():
    assert run_name("episodic", "history", 3) == "episodic-history-seed3"
    assert run_name("non-episodic", "paper", 0, "lr3e-4") == "non-episodic-paper-seed0-lr3e-4"


def test_tensorboard_option_refuses_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    for cmd in (["train"], ["reproduce"]):
        res = subprocess.run([sys.executable, "-m", "xdrone.cli", *cmd, "--tensorboard", str(f / "runs")],
                             capture_output=True, text=True, timeout=60)
        lines = [line for line in res.stderr.splitlines() if line.strip()]
        assert res.returncode == 2 and len(lines) == 1 and "is a file" in lines[0] and "--tensorboard" in lines[0]
