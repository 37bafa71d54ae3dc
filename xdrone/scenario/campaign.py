"""Campaigns: many missions (or campaign scripts) run one after another here, or at once as Ray tasks.

`xdrone fidelity --flight N`, `xdrone evaluate --flight N` and `bench/faults.py` hand their units of
work to `run_units` with `--cluster local` (the default: one after another in this process) or
`--cluster ray` (each unit one Ray task of one CPU, on a Ray started here for the command and shut
down after it, or on the cluster at `--address` / RAY_ADDRESS). Either way the results come back in
the order of the units, so what the caller computes from them (a fidelity score that draws from one
random stream flight after flight, a table) is the local run's.

A mission on Ray flies in a scratch folder of the node it lands on, with its own free UDP ports
(`xdrone.scenario.launcher` picks them when the vehicle starts), and returns every file it wrote,
which the driver writes into the mission's folder: a cluster's nodes need the project installed, not
a shared disk. A model that is not at the same path on the node travels with the task. Missions fly
in lockstep, so a seeded mission is the same flight wherever and beside whatever it runs.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from protocol.errors import XdroneError

CLUSTERS = ("local", "ray")
MODEL_SUFFIXES = (".zip", ".npz", ".json")
"""The model folder's files a pilot reads (the model, its training estimates, train.json), shipped to a node that
lacks them; the training's CSV logs and TensorBoard runs stay behind."""
PORT_TAKEN = "Address already in use"
PORT_RETRIES = 3
"""Times a mission is started again when its vehicle could not open a port another mission took meanwhile."""
CONNECT_TIMEOUT_S = 5.0
"""Wall-clock seconds to reach a cluster's address before calling it unreachable."""


def add_cluster_arguments(p: Any, what: str = "mission") -> None:
    """--cluster and --address, as `xdrone sweep` has them."""
    p.add_argument("--cluster", choices=CLUSTERS, default="local",
                   help=f"local: one {what} after another here (default); ray: each {what} a Ray task, on a Ray "
                        "started here for the command or on the cluster at --address / RAY_ADDRESS (docs/campaigns.md)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="the Ray cluster to join, HOST:PORT or ray://HOST:PORT (with --cluster ray)")


def check_cluster(cluster: str, address: str | None) -> None:
    """XdroneError (one line) for an unknown cluster, --address without --cluster ray, or Ray missing."""
    if cluster not in CLUSTERS:
        raise XdroneError(f"--cluster must be one of {', '.join(CLUSTERS)}, got {cluster!r}")
    if address is not None and cluster != "ray":
        raise XdroneError("--address needs --cluster ray")
    if cluster == "ray":
        from learner.experiments.sweep_ray import check_ray

        try:
            check_ray()
        except ValueError as exc:
            raise XdroneError(str(exc)) from None
        if address is not None:
            check_address(address)


def check_address(address: str) -> None:
    """XdroneError unless something listens at the cluster's HOST:PORT (`auto` is left to Ray)."""
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[1] if "://" in address else address
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise XdroneError(f"--address must be HOST:PORT or ray://HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise XdroneError(f"no Ray cluster answers at --address {address}: {exc.strerror or exc}") from None


def start_ray(address: str | None) -> bool:
    """Connect to (or start) Ray as `xdrone sweep` does (`sweep_ray.init_ray`), an unreachable or failing address a
    one-line error; True if this call started it (and so shuts it down)."""
    import ray

    from learner.experiments.sweep_ray import init_ray

    address = address or os.environ.get("RAY_ADDRESS") or None
    if address is not None and not ray.is_initialized():
        check_address(address)
    try:
        return init_ray(address)
    except (ConnectionError, RuntimeError, ValueError, TimeoutError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise XdroneError(f"Ray at {address or 'this machine'} could not be joined: {first}") from None


class Progress:
    """A rich progress bar over a campaign's units (the CLI's other bars are rich too)."""

    def __init__(self, total: int, show: bool, label: str, unit: str) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress as Bar, TextColumn, TimeElapsedColumn

        self.bar = Bar(TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(), TextColumn(unit),
                       TimeElapsedColumn(), disable=not show, transient=False)
        self.task = self.bar.add_task(unit, total=total)

    def __enter__(self) -> "Progress":
        self.bar.__enter__()
        return self

    def advance(self) -> None:
        """One more unit done."""
        self.bar.advance(self.task, 1)

    def __exit__(self, *exc: object) -> None:
        self.bar.__exit__(*exc)


def run_units(fn: Callable[..., Any], args: Sequence[tuple], cluster: str = "local", address: str | None = None,
              label: str = "campaign", unit: str = "missions", show_progress: bool = True) -> Iterator[Any]:
    """fn(*a) for each a in `args`, yielded in the order of `args`: here one after another, or as Ray tasks.

    On Ray every unit is submitted at once and each result is yielded as soon as those before it are in,
    so a caller that prints or scores result by result does so in the local run's order.
    """
    check_cluster(cluster, address)
    if cluster == "local":
        with Progress(len(args), show_progress, label, unit) as bar:
            for a in args:
                result = fn(*a)
                bar.advance()
                yield result
        return
    import ray

    started = start_ray(address)
    pending: list = []
    try:
        remote = ray.remote(num_cpus=1)(fn)
        refs = [remote.remote(*a) for a in args]
        index = {ref: i for i, ref in enumerate(refs)}
        done: dict[int, Any] = {}
        pending = list(refs)
        nxt = 0
        with Progress(len(args), show_progress, f"{label} (Ray)", unit) as bar:
            while nxt < len(refs):
                ready, pending = ray.wait(pending, num_returns=1)
                done[index[ready[0]]] = _get(ray, ready[0])
                bar.advance()
                while nxt in done:
                    yield done.pop(nxt)
                    nxt += 1
    finally:
        for ref in pending:  # stopped early (an error, Ctrl-C): a cluster does not fly the rest for nobody
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


def _get(ray: Any, ref: Any) -> Any:
    """A task's result; a task's XdroneError as the one line it is, not Ray's traceback around it."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, XdroneError):
            raise XdroneError(str(cause)) from None
        raise


@dataclass
class Flown:
    """How one mission ended and where its artefacts are (the picklable part of a `ScenarioRun`)."""

    folder: Path
    pilot_code: int | None
    pilot_error: str = ""
    child_failure: str = ""
    wall_time_s: float = 0.0
    ports: dict[str, int] = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)
    """Every file the mission wrote, by path in its folder (only from a Ray task; written out by the driver)."""

    @property
    def tlog(self) -> Path:
        """The mission's telemetry log."""
        return self.folder / "session.tlog"

    @property
    def flight_log(self) -> Path:
        """The pilot's flight log (JSON)."""
        return self.folder / "flight.json"


@dataclass(frozen=True)
class Mission:
    """One mission of a campaign: its mission file's text, the folder it flies in and the model the text names."""

    toml: str
    folder: Path
    model: Path


def fly_here(mission: Mission) -> Flown:
    """Fly one mission in its folder, on this machine (again, when its vehicle lost a port to another's start)."""
    import shutil

    from xdrone.scenario.file import load_scenario
    from xdrone.scenario.launcher import run_scenario

    for attempt in range(PORT_RETRIES + 1):
        mission.folder.mkdir(parents=True, exist_ok=True)
        path = mission.folder / "mission.toml"
        path.write_text(mission.toml)
        try:
            run = run_scenario(load_scenario(path), mission.folder)
        except XdroneError as exc:
            # The launcher's ports are free when it picks them, and the vehicle binds them a few seconds later:
            # a mission starting beside it may take one in between. Nothing has flown yet, so fly it again.
            if PORT_TAKEN not in str(exc) or attempt == PORT_RETRIES:
                raise
            shutil.rmtree(mission.folder)
            continue
        return Flown(mission.folder, run.pilot_code, run.pilot_error, run.child_failure, run.wall_time_s,
                     dict(run.ports))
    raise AssertionError("unreachable")


def fly_task(mission: Mission, model_files: dict[str, bytes]) -> Flown:
    """A Ray task: fly one mission in a scratch folder of this node and return its files with how it ended."""
    with tempfile.TemporaryDirectory(prefix="xdrone-campaign-") as tmp:
        scratch = Path(tmp)
        text = mission.toml
        if not mission.model.exists():  # another machine: the model came with the task
            for rel, data in model_files.items():
                (scratch / "model").mkdir(exist_ok=True)
                (scratch / "model" / rel).write_bytes(data)
            text = text.replace(json.dumps(str(mission.model)), json.dumps(str(scratch / "model" / mission.model.name)))
        flown = fly_here(Mission(text, scratch / "flight", mission.model))
        folder = scratch / "flight"
        flown.files = {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
                       if p.is_file() and p.name != "mission.toml"}
    # a failure names the child's log by its path: the one it will have in the mission's folder
    flown.pilot_error = flown.pilot_error.replace(str(folder), str(mission.folder))
    flown.child_failure = flown.child_failure.replace(str(folder), str(mission.folder))
    flown.folder = mission.folder
    return flown


def model_files(model: Path) -> dict[str, bytes]:
    """The files of the model's folder that a pilot reads, by name."""
    return {p.name: p.read_bytes() for p in sorted(model.parent.iterdir())
            if p.is_file() and p.suffix in MODEL_SUFFIXES}


def fly_missions(missions: Sequence[Mission], cluster: str = "local", address: str | None = None,
                 label: str = "flying", show_progress: bool = True) -> Iterator[Flown]:
    """Fly the missions here or on Ray (`run_units`); each one's artefacts end up in its folder, in order."""
    if cluster == "local":
        yield from run_units(fly_here, [(m,) for m in missions], cluster, address, label, "missions", show_progress)
        return
    shipped: dict[Path, dict[str, bytes]] = {}
    args = []
    for m in missions:
        if m.model not in shipped:
            shipped[m.model] = model_files(m.model)
        args.append((m, shipped[m.model]))
    # iterated to its end (not zipped, which stops short of it), so the Ray this started is shut down right after
    for i, flown in enumerate(run_units(fly_task, args, cluster, address, label, "missions", show_progress)):
        m = missions[i]
        m.folder.mkdir(parents=True, exist_ok=True)
        (m.folder / "mission.toml").write_text(m.toml)
        for rel, data in flown.files.items():
            path = m.folder / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        flown.files = {}
        yield flown
