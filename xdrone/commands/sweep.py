"""`xdrone sweep FILE.toml`: a grid of tasks x observation modes x seeds x DQN settings, locally or on Ray."""

from __future__ import annotations

import argparse
from pathlib import Path

from protocol.errors import XdroneError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `xdrone sweep`."""
    p.add_argument("file", type=Path, help="the sweep file (TOML, see docs/sweep.md and mission_files/sweeps/)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/sweep/<file name>)")
    p.add_argument("--cluster", choices=("local", "ray"), default="local",
                   help="local: worker processes on this machine (default); ray: one Ray task per batch of seeds "
                        "(ray.init() here, or the cluster at --address / RAY_ADDRESS)")
    p.add_argument("--address", default=None, help="the Ray cluster to join (with --cluster ray)")
    p.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2, one per core)")
    p.add_argument("--tensorboard", type=Path, default=None, metavar="DIR",
                   help="write every agent's training curves to DIR/<task>-<obs>-seed<N>-<setting>")


def run(args: argparse.Namespace) -> int:
    """Check the file and options, run the grid, print the table and where everything is."""
    from learner.experiments.sweep_config import load_sweep

    try:
        cfg = load_sweep(args.file)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    if args.jobs < 1:
        raise XdroneError(f"--jobs must be at least 1, got {args.jobs}")
    if args.address is not None and args.cluster != "ray":
        raise XdroneError("--address needs --cluster ray")
    if args.cluster == "ray":
        from learner.experiments.sweep_ray import check_ray

        try:
            check_ray()
        except ValueError as exc:
            raise XdroneError(str(exc)) from None
    out = args.out or Path("runs/sweep") / args.file.stem
    from xdrone.folder_options import check_folder

    check_folder(out, "--out", "the sweep")
    if args.tensorboard is not None:
        from xdrone.folder_options import check_tensorboard

        check_tensorboard(args.tensorboard)
    from learner.experiments.sweep import run_sweep

    doc = run_sweep(cfg, out, args.cluster, args.address, args.jobs, args.tensorboard)
    print((out / "sweep.md").read_text(), end="")
    print(f"table: {out / 'sweep.csv'}  {out / 'sweep.md'}")
    print(f"figure: {doc['figure']}")
    if args.tensorboard is not None:
        print(f"curves: tensorboard --logdir {args.tensorboard}")
    print(f"output: {out}")
    return 0
