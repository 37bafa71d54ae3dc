"""`xdrone vehicle`, held from boot until a lockstep client grants time (`Runner(lockstep_boot_s=...)`).

Run: .venv/bin/python bench/lockstep_vehicle.py [any `xdrone vehicle` option]

The same vehicle, links and output as `xdrone vehicle` (its own `run()`), with simulated time
held at 0 until the pilot's first lockstep grant (at most BOOT_S wall-clock seconds), so a
seeded flight repeats exactly. A stand-in for `xdrone vehicle --lockstep` until the vehicle's
command line has that flag (the determinism bench and tests start it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import autopilot.runner as runner  # noqa: E402
from protocol.errors import XdroneError  # noqa: E402
from xdrone.commands import vehicle as vehicle_command  # noqa: E402

BOOT_S = 120.0
"""Wall-clock seconds the vehicle waits at boot for the first grant (a pilot loads its model meanwhile)."""


class BootHeldRunner(runner.Runner):
    """The runner, holding from boot for the first lockstep client."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("lockstep_boot_s", BOOT_S)
        super().__init__(*args, **kwargs)


def main(argv: list[str] | None = None) -> int:
    """Parse `xdrone vehicle` options and run it with the boot-held runner."""
    parser = argparse.ArgumentParser(prog="lockstep_vehicle", description=__doc__.splitlines()[0])
    vehicle_command.add_arguments(parser)
    args = parser.parse_args(argv)
    runner.Runner = BootHeldRunner  # `xdrone vehicle`'s run() takes the runner from this module when it runs
    try:
        return vehicle_command.run(args)
    except XdroneError as exc:
        print(f"lockstep_vehicle: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
