"""`xdrone ARGS` in the test's own process: the same main() the console script calls, without a subprocess's
seconds of imports. For bad-input and short commands; anything that must be a real process (signals, exit
through `entry()`, trainings, missions) stays a subprocess."""

from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout
from types import SimpleNamespace


def run_in_process(*args: str) -> SimpleNamespace:
    """Run `xdrone ARGS`; returncode, stdout and stderr as subprocess.run would give them."""
    from xdrone.cli import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's usage errors, --help, --version
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())
