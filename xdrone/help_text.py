"""Help texts that say their defaults: a note added to an option a shared helper defined."""

from __future__ import annotations

import argparse


def note_default(parser: argparse.ArgumentParser, option: str, default: str) -> None:
    """Append "(default ...)" to the help of `option`, which a shared helper added without saying it."""
    for action in parser._actions:  # argparse offers no public lookup of an action by its option string
        if option in action.option_strings and action.help and "default" not in action.help:
            action.help += f" (default {default})"
