"""The fault campaigns, as ArduPilot's autotest runs them: every campaign, or the ones named.

    .venv/bin/python bench/faults.py                 # all campaigns, full size
    .venv/bin/python bench/faults.py links fuzz      # only these
    .venv/bin/python bench/faults.py --list
    .venv/bin/python bench/faults.py --cluster ray   # each campaign a Ray task (docs/campaigns.md)

Each campaign is its own script (`bench/faults_<name>.py`, runnable alone with its own options);
this runner starts each one as a separate process, so a crash or a hang in one (each has a wall
clock limit) is reported and the others still run. It ends with one table: campaign, exit code,
wall time, and the script's last summary line. Figures go to docs/figures/faults-<name>.png and
the tables to docs/faults/<name>.md (summary: docs/faults/README.md).

With --cluster ray every campaign is a Ray task of its own (`xdrone.scenario.campaign`), all at once on
a Ray started here or on the cluster at --address; a task's figures and tables written under docs/ come
back to this checkout (on a node of another machine they were written in its checkout); its runs/ folder
stays where it ran. The table lists the campaigns in the order asked, whichever ends first.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
DOCS = BENCH.parent / "docs"
CAMPAIGNS: dict[str, str] = {
    "links": "loss, latency, jitter, duplication, reordering and corruption on every link of a mission",
    "signing": "MAVLink 2 signing: unsigned, wrong key, replayed and right-key traffic",
    "failsafes": "battery low / critical, GPS dropout and EKF failsafe, GCS loss",
    "weather": "steady wind 0-8 m/s from 8 directions with gusts: settle time, overshoot, fence",
    "fence": "10 000 random and adversarial GUIDED targets against the fence",
    "fuzz": "100 000 random, truncated, oversized and wild-field packets into vehicle and station",
    "soak": "2 simulated hours of non-episodic flight: memory, tlog completeness, replay",
    "determinism": "50 repeated seeded flights with the agent in lockstep: identical or not",
}
LIMIT_S = 3 * 3600.0


def run_campaign(name: str, limit_s: float) -> tuple[int | None, float, str]:
    """Run one campaign script; return its exit code (None on timeout), wall time and last line."""
    script = BENCH / f"faults_{name}.py"
    if not script.exists():
        return -1, 0.0, f"{script.name} is missing"
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    last = ""
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            print(f"[{name}] {line}", end="", flush=True)
            if line.strip():
                last = line.strip()
            if time.monotonic() - t0 > limit_s:
                raise TimeoutError
        return proc.wait(timeout=30), time.monotonic() - t0, last
    except TimeoutError:
        return None, time.monotonic() - t0, f"stopped after {limit_s:.0f} s"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)


def campaign_task(name: str, limit_s: float) -> tuple[int | None, float, str, dict[str, bytes]]:
    """run_campaign, and the files under docs/ it wrote (by path from docs/), for a driver on another machine."""
    t0 = time.time()
    code, wall, last = run_campaign(name, limit_s)
    written = {str(p.relative_to(DOCS)): p.read_bytes() for p in sorted(DOCS.rglob("*"))
               if p.is_file() and p.stat().st_mtime >= t0}
    return code, wall, last, written


def run_here(name: str, limit_s: float) -> tuple[int | None, float, str, dict[str, bytes]]:
    """run_campaign in this process: its files are written already."""
    return (*run_campaign(name, limit_s), {})


class OneLineErrors(argparse.ArgumentParser):
    """Usage errors on one line, exit status 2 (as `xdrone` reports them)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    """Run the chosen campaigns and print the summary table; exit 1 if any failed."""
    from protocol.errors import XdroneError
    from xdrone.scenario.campaign import add_cluster_arguments, check_cluster, run_units

    ap = OneLineErrors(prog="faults.py", description=__doc__.splitlines()[0])
    ap.add_argument("campaigns", nargs="*", metavar="NAME", help=f"campaigns to run (default all: {', '.join(CAMPAIGNS)})")
    ap.add_argument("--list", action="store_true", help="list the campaigns and exit")
    ap.add_argument("--limit", type=float, default=LIMIT_S, help="wall-clock limit per campaign, seconds")
    add_cluster_arguments(ap, "campaign")
    args = ap.parse_args(argv)
    if args.list:
        for name, what in CAMPAIGNS.items():
            print(f"{name:12s} {what}")
        return 0
    unknown = [c for c in args.campaigns if c not in CAMPAIGNS]
    if unknown:
        print(f"faults.py: unknown campaign {unknown[0]!r}; choose from {', '.join(CAMPAIGNS)}", file=sys.stderr)
        return 2
    names = args.campaigns or list(CAMPAIGNS)
    rows = []
    try:
        check_cluster(args.cluster, args.address)
        task = run_here if args.cluster == "local" else campaign_task
        units = run_units(task, [(name, args.limit) for name in names], args.cluster, args.address, "faults",
                          "campaigns", show_progress=args.cluster != "local")
        for i, (code, wall, last, written) in enumerate(units):  # to the end: Ray shuts down before the table
            name = names[i]
            for rel, data in written.items():
                path = DOCS / rel
                if not path.exists() or path.read_bytes() != data:  # ran on another machine
                    path.parent.mkdir(parents=True, exist_ok=True)
                    path.write_bytes(data)
            rows.append((name, code, wall, last))
    except XdroneError as exc:
        print(f"faults.py: error: {exc}", file=sys.stderr)
        return exc.exit_code
    print("\n| campaign | exit | wall s | summary |\n|---|---|---|---|")
    for name, code, wall, last in rows:
        print(f"| {name} | {'timeout' if code is None else code} | {wall:.0f} | {last} |")
    return 0 if all(code == 0 for _, code, _, _ in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
