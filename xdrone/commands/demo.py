"""`xdrone demo`: a short reproduction on built-in defaults (one agent per task), with explanations."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone demo`."""
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder (default runs/demo)")
    p.add_argument("--steps", type=int, default=12_000, help="time steps per agent (default 12 000)")


def run(args: argparse.Namespace) -> int:
    """One seed per task in the history observation, then the explanation sentences."""
    from xdrone.commands.reproduce import reproduce

    reproduce(args.out, [0], ["history"], args.steps, jobs=2, eval_episodes=100)
    return 0
