"""The `--method` option every explaining subcommand takes (station, replay, why, explain, fidelity)."""

from __future__ import annotations

import argparse

from introspection.estimators import DEFAULT, ESTIMATORS, METHODS


def add_method_argument(parser: argparse.ArgumentParser) -> None:
    """`--method NAME`: which success estimator to show; the default is the one the fidelity audit shows true."""
    names = "; ".join(f"{name}: {cls.summary}" for name, cls in ESTIMATORS.items())
    parser.add_argument("--method", choices=METHODS, default=DEFAULT, metavar="NAME",
                        help=f"success estimator (default {DEFAULT}). {names}")
