"""The `xdrone` program: one subcommand per job, each in its own module under xdrone/commands.

Subcommand modules are imported lazily, so `xdrone --help` and the light subcommands do not
pay for importing torch or JSBSim.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

# Set before numpy loads: the pilot, the vehicle and the station share a few cores, and the pilot's rollouts multiply
# small matrices, where BLAS threads waiting for a busy core cost more than they give (the carried estimate ran 2.5x
# slower with them on 2 cores, bench/estimate_speed.py). A user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from protocol.errors import XdroneError  # noqa: E402
from xdrone import __version__  # noqa: E402

DESCRIPTION = """An explainable drone autopilot. A reinforcement-learning agent (DQN) searches a square for a
mailbox, flying a simulated quadcopter (JSBSim F450) through an ArduCopter-compatible MAVLink
vehicle; a ground station explains each decision in plain words ("I moved left because it has a
success probability of 99 %, whereas ..."), which MAVProxy, QGroundControl and MAVSDK show as
STATUSTEXT. Train agents, reproduce the paper's experiment, run the vehicle for your own ground
station, fly an agent, explain and replay its decisions."""

EPILOG = """start here:
  xdrone demo                                  two scripted missions with the shipped models, live
  xdrone mission mission_files/demo-episodic.toml
  xdrone vehicle                               a vehicle for MAVProxy / QGroundControl on 127.0.0.1
  xdrone COMMAND --help                        the options of one command"""

# name -> (module, one-line help). Each module defines `add_arguments(parser)` and `run(args) -> int`.
COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("xdrone.commands.train", "train one DQN agent on a grid task"),
    "reproduce": ("xdrone.commands.reproduce", "reproduce the paper: both tasks x 5 agents, logs, results and figures"),
    "explain": ("xdrone.commands.explain", "print the success probabilities and the explanation for one state"),
    "vehicle": ("xdrone.commands.vehicle", "run the simulated ArduCopter-compatible vehicle (JSBSim F450)"),
    "fly": ("xdrone.commands.fly", "fly a trained agent through a MAVLink vehicle"),
    "station": ("xdrone.commands.station", "ground station: explain every decision as STATUSTEXT"),
    "fidelity": ("xdrone.commands.fidelity", "score every success estimator of a model against Monte-Carlo truth"),
    "why": ("xdrone.commands.why", "counterfactual question about one decision in a log"),
    "replay": ("xdrone.commands.replay", "regenerate the explanations offline from a .tlog"),
    "mission": ("xdrone.commands.mission", "run a scripted mission (vehicle, station and pilot as processes)"),
    "demo": ("xdrone.commands.demo", "the default demo with the shipped models"),
    "relay": ("xdrone.commands.relay", "MAVLink relay that injects link faults (loss, latency, jitter, duplicates, reordering, corruption)"),
    "sweep": ("xdrone.commands.sweep", "train a grid of tasks x observations x seeds x DQN settings (locally or on Ray)"),
    "evaluate": ("xdrone.commands.evaluate", "evaluate an agent in flight: success, moves, finds, time and energy per find"),
    "review": ("xdrone.commands.review", "a flight review page (HTML, offline) for a .tlog: path, decisions, telemetry"),
}


class OneLineErrors(argparse.ArgumentParser):
    """argparse with its errors on one line (argparse prints the whole usage first), exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """Build the top-level parser; only the chosen subcommand's module is imported."""
    parser = OneLineErrors(prog="xdrone", description=DESCRIPTION, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"xdrone {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            mod = importlib.import_module(module)
            mod.add_arguments(p)
            p.set_defaults(_run=mod.run)
    return parser


def _die_with_parent() -> bool:
    """A launcher's child: the kernel sends us SIGTERM when the launcher dies, even by SIGKILL. True for a child."""
    from xdrone.scenario.processes import PARENT_ENV

    parent = os.environ.pop(PARENT_ENV, None)
    if not parent or not sys.platform.startswith("linux"):
        return bool(parent)
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return True
    if str(os.getppid()) != parent:  # the launcher died before prctl took effect
        sys.exit(143)
    return True


def _take_ctrl_c_from_the_launcher() -> None:
    """A launcher's child obeys the launcher's SIGINT even when it inherited SIGINT ignored: a shell without job
    control starts background commands so (`xdrone mission ... &` in a script, CI runners), and the launcher's
    gentle stop of its children is a SIGINT. The signal is still blocked here (processes.Child), and Linux keeps
    a blocked signal pending even while it is ignored, so one sent during the imports is delivered at the unblock."""
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `xdrone` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = "xdrone"
    try:
        launched = _die_with_parent()
        parser = build_parser(argv)  # imports the command's modules: a Ctrl-C may land here too
        args = parser.parse_args(argv)
        if launched:
            _take_ctrl_c_from_the_launcher()
        # A launcher's child starts with SIGINT blocked (processes.Child): a Ctrl-C that came during the
        # imports above is delivered here, inside the handler below, instead of where a bare `except:` hides it.
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        if not getattr(args, "_run", None):
            parser.print_help()
            return 2
        command = f"xdrone {args.command}"
        return int(args._run(args) or 0)
    except XdroneError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return 130


def _exit_at_once_on_stop_signals() -> None:
    """After the command is done, a further Ctrl-C, SIGTERM or SIGHUP ends the process at once with 128 + the
    signal, instead of a traceback from the interpreter's teardown (a user hammering Ctrl-C)."""
    # the handlers first: a signal landing during the flush would otherwise raise KeyboardInterrupt there
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda signum, _frame: os._exit(128 + signum))
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


def entry() -> None:
    """The `xdrone` console script: run the command, then exit with its code."""
    code = main()
    _exit_at_once_on_stop_signals()
    sys.exit(code)


if __name__ == "__main__":
    entry()
