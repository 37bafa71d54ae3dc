"""The agents judged in flight: `xdrone evaluate --flight` for each agent, world setting and seed, and their tables.

Each cell (agent, setting, seed) is one `xdrone evaluate --flight` campaign (its Python function, the estimates off:
they never steer the agent) written to OUT/<agent>/<setting>/seed<k>/evaluation.json; a cell already there is not
flown again, so a stopped run continues where it stopped. The layouts and starts depend only on the seed, so an
episodic agent flies the same layouts at every setting: "1 m / exact" is the moves at 1 m over those on the same
flights with an exact sensor. Then the tables (per seed and pooled) go into docs/agents.md between its markers, and
the figure into docs/figures/agents-flight.png.

    .venv/bin/python bench/agents_flight.py --out runs/agents-flight            # fly what is missing, then report
    .venv/bin/python bench/agents_flight.py --out runs/agents-flight --report   # the tables and figure only
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from learner.experiments.flight_evaluation import summarise  # noqa: E402

DR = "runs/noise/episodic-belief-dr/dr-noise0-1.5-fail0-0.1/belief/episodic/seed0"


@dataclass(frozen=True)
class Agent:
    """One agent of the campaign."""

    name: str
    path: str
    note: str


@dataclass(frozen=True)
class Setting:
    """One world the agents fly in."""

    name: str
    range_noise: float
    wind: tuple[float, float]
    label: str


AGENTS = [Agent("episodic-belief", "mission_files/models/episodic-belief", "shipped, the episodic demo's"),
          Agent("episodic-belief-dr", DR, "trained with noise (domain randomised), training seed 0 (the first, not chosen); "
                "a candidate"),
          Agent("non-episodic-belief", "mission_files/models/non-episodic-belief",
                "trained with noise, shipped, the non-episodic demo's"),
          Agent("non-episodic-history2", "mission_files/models/non-episodic-history2", "shipped, for reference")]
SETTINGS = [Setting("n0", 0.0, (0.0, 0.0), "exact"), Setting("n1", 1.0, (0.0, 0.0), "1 m"),
            Setting("n1-w6", 1.0, (6.0, 2.0), "1 m + wind 6 m/s")]
SEEDS = (1, 2, 3)
FIGURE = ROOT / "docs" / "figures" / "agents-flight.png"
EPISODIC_FLIGHTS = 4
NON_EPISODIC_FLIGHTS, NON_EPISODIC_MOVES = 2, 200
FIRST = [("non-episodic", "n1-w6"), ("episodic", "n0"), ("episodic", "n1")]
"""The cells flown first (the goals' own settings); the rest after."""


def task_of(agent: Agent) -> str:
    """The agent's task, from its train.json."""
    return json.loads((ROOT / agent.path / "train.json").read_text())["task"]


def cells() -> list[tuple[Agent, Setting, int]]:
    """Every (agent, setting, seed), the goals' settings first, seeds in order within each."""
    order = FIRST + [(t, s.name) for t in ("episodic", "non-episodic") for s in SETTINGS if (t, s.name) not in FIRST]
    return [(a, s, seed) for task, name in order for s in SETTINGS if s.name == name
            for a in AGENTS if task_of(a) == task for seed in SEEDS]


def fly_cell(agent: Agent, setting: Setting, seed: int, folder: Path, flights: int | None = None) -> dict:
    """One `xdrone evaluate --flight` campaign (`flights`: the task's default); its evaluation.json as the command
    writes it."""
    from learner.dqn.model_io import load_agent
    from xdrone.commands.evaluate import fly

    model = load_agent(ROOT / agent.path)
    episodic = model.task == "episodic"
    flights = flights or (EPISODIC_FLIGHTS if episodic else NON_EPISODIC_FLIGHTS)
    steps = None if episodic else NON_EPISODIC_MOVES
    t0 = time.perf_counter()
    records = fly(model, flights, setting.range_noise, setting.wind, seed, steps, folder, show_progress=False,
                  estimates=False)
    result = {"model": agent.path, "task": model.task, "obs_mode": model.obs_mode, "range_noise": setting.range_noise,
              "wind": list(setting.wind), "seed": seed, "estimates": False, "records": records,
              "summary": summarise(model.task, records), "wall_s": round(time.perf_counter() - t0, 1)}
    (folder / "evaluation.json").write_text(json.dumps(result, indent=2))
    return result


def load(out: Path) -> dict[tuple[str, str, int], dict]:
    """The cells flown so far."""
    found = {}
    for a, s, seed in cells():
        path = out / a.name / s.name / f"seed{seed}" / "evaluation.json"
        if path.exists():
            found[(a.name, s.name, seed)] = json.loads(path.read_text())
    return found


def _episodic(records: list[dict], exact: list[dict] | None) -> dict:
    """`summarise`'s success and moves / shortest (successes), and the moves against the exact sensor's on the same
    layouts (flights found in both)."""
    s = summarise("episodic", records)
    out = {"flights": s["flights"], "found": sum(r["finds"] >= 1 for r in records), "success": s["success"],
           "over_shortest": s["moves_over_shortest"], "moves": s["moves"], "errors": s["errors"]}
    if exact is not None:
        pairs = [(r["moves"], e["moves"]) for r, e in zip(records, exact) if r["finds"] >= 1 and e["finds"] >= 1]
        out["vs_exact"] = sum(a for a, _ in pairs) / sum(b for _, b in pairs) if pairs else None
    return out


def _non_episodic(records: list[dict]) -> dict:
    """`summarise`'s finds per 1000 moves over the flights, and the fewest finds on one flight."""
    s = summarise("non-episodic", records)
    return {"flights": s["flights"], "moves": s["moves"], "finds": s["finds"], "per_1000": s["finds_per_1000_moves"],
            "fewest": min((r["finds"] for r in records), default=None), "errors": s["errors"]}


def figures(found: dict) -> dict[tuple[str, str], dict]:
    """Per (agent, setting): the figures per seed and pooled over the seeds flown, in seed order."""
    out: dict[tuple[str, str], dict] = {}
    for a in AGENTS:
        episodic = task_of(a) == "episodic"
        for s in SETTINGS:
            per_seed, pooled, pooled_exact = {}, [], []
            for seed in SEEDS:
                cell = found.get((a.name, s.name, seed))
                if cell is None:
                    continue
                recs = cell["records"]
                if episodic:
                    ex = found.get((a.name, "n0", seed))
                    exact = ex["records"] if ex is not None and s.name != "n0" else None
                    per_seed[seed] = _episodic(recs, exact)
                    if exact is not None:
                        pooled_exact += exact
                else:
                    per_seed[seed] = _non_episodic(recs)
                pooled += recs
            if not per_seed:
                continue
            if episodic:
                # pooled against the exact flights only where every seed flown has its exact flights
                exact = pooled_exact if s.name != "n0" and len(pooled_exact) == len(pooled) else None
                all_ = _episodic(pooled, exact)
            else:
                all_ = _non_episodic(pooled)
            out[(a.name, s.name)] = {"seeds": per_seed, "all": all_}
    return out


def _f(v, fmt: str) -> str:
    return "-" if v is None else fmt.format(v)


def _per_seed(figs: dict, task: str) -> str:
    """The flights per seed of the task's cells ("4", or "2-10" where they differ)."""
    n = sorted({c["flights"] for (a, _), f in figs.items() for c in f["seeds"].values()
                if task_of(next(x for x in AGENTS if x.name == a)) == task})
    return "-" if not n else (str(n[0]) if len(n) == 1 else f"{n[0]}-{n[-1]}")


def _seeds(fig: dict, key: str, fmt: str) -> str:
    """The pooled figure and each seed's in brackets: "1.19x (1.23 / 1.22 / 1.12)"."""
    each = [fig["seeds"].get(k) for k in SEEDS]
    return f"{_f(fig['all'].get(key), fmt)} (" + " / ".join("-" if c is None else _f(c.get(key), fmt) for c in each) + ")"


def tables(figs: dict) -> str:
    """The flight tables: one line per agent and setting, all seeds pooled and in brackets each seed's own."""
    ep = ["| agent | setting | flights | success | moves / shortest path | moves / the exact sensor's |",
          "|---|---|---|---|---|---|"]
    ne = ["| agent | setting | moves | finds per 1000 moves | fewest finds on one flight |", "|---|---|---|---|---|"]
    for a in AGENTS:
        for s in SETTINGS:
            fig = figs.get((a.name, s.name))
            if fig is None:
                continue
            al = fig["all"]
            if task_of(a) == "episodic":
                ep.append(f"| {a.name} | {s.label} | {al['flights']} | {al['found']} of {al['flights']} "
                          f"({_f(al['success'], '{:.0%}')}) | {_seeds(fig, 'over_shortest', '{:.2f}x')} | "
                          + ("-" if s.name == "n0" else _seeds(fig, "vs_exact", "{:.2f}x")) + " |")
            else:
                ne.append(f"| {a.name} | {s.label} | {al['moves']} | {_seeds(fig, 'per_1000', '{:.1f}')} | "
                          f"{_seeds(fig, 'fewest', '{:d}')} |")
    errors = sum(f["all"]["errors"] for f in figs.values())
    return "\n".join([
        f"Episodic, {_per_seed(figs, 'episodic')} flights per seed, one episode each: the finds; moves / shortest path "
        "(Manhattan, start to mailbox), the mean over the finds; the moves against those of the same layouts flown with "
        "an exact sensor (summed over the flights found in both). All seeds pooled, in brackets seeds 1 / 2 / 3:", "",
        *ep, "",
        f"Non-episodic, {_per_seed(figs, 'non-episodic')} flights of {NON_EPISODIC_MOVES} moves per seed: finds per "
        "1000 moves flown and the fewest finds on one flight; all seeds pooled, in brackets seeds 1 / 2 / 3:", "",
        *ne, "", f"Flights that ended in an error: {errors}."])


def figure(figs: dict, path: Path) -> None:
    """Episodic moves / shortest and non-episodic finds per 1000 moves per setting: bars pooled, dots per seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, task, key, label, goal in ((axes[0], "episodic", "over_shortest", "moves / shortest path", None),
                                       (axes[1], "non-episodic", "per_1000", "finds per 1000 moves", 25.0)):
        agents = [a for a in AGENTS if task_of(a) == task]
        width = 0.8 / len(agents)
        named: set[str] = set()
        for j, a in enumerate(agents):
            xs = np.arange(len(SETTINGS)) + (j - (len(agents) - 1) / 2) * width
            for x, s in zip(xs, SETTINGS):
                f = figs.get((a.name, s.name))
                if f is None or f["all"][key] is None:
                    continue
                ax.bar(x, f["all"][key], width * 0.9, color=f"C{j}", label=None if a.name in named else a.name)
                named.add(a.name)
                vals = [c[key] for c in f["seeds"].values() if c[key] is not None]
                ax.plot([x] * len(vals), vals, "k.", ms=6)
        if goal is not None:
            ax.axhline(goal, color="k", ls="--", lw=1, label=f"goal {goal:g}")
        ax.set_xticks(np.arange(len(SETTINGS)), [s.label for s in SETTINGS])
        ax.set_ylim(0, ax.get_ylim()[1] * 1.2)  # room for the legend above the bars
        ax.set_ylabel(label)
        ax.set_title(task)
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle("agents in flight: bars all seeds, dots each seed (1-3)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _rel(path: Path) -> str:
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def write_report(found: dict, doc: Path, fig: Path, out: Path, marker: str = "agents_flight",
                 command: str = "bench/agents_flight.py") -> None:
    """The tables into `doc` between the markers `marker` (none there: no change), headed by the command that
    remakes them, the figure into `fig`, the figures as
    JSON into `out`."""
    from doc_table import write_between_markers

    figs = figures(found)
    write_between_markers(doc, marker, tables(figs), f"Remade by `{command}` (the figure: {_rel(fig)}).")
    figure(figs, fig)
    (out / "figures.json").write_text(json.dumps({f"{k[0]} {k[1]}": v for k, v in figs.items()}, indent=1))
    print(tables(figs))


def main(argv: list[str] | None = None) -> int:
    """Fly the missing cells (unless --report), then write the tables and the figure."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "agents-flight")
    p.add_argument("--report", action="store_true", help="write the tables and figure from the cells flown, fly none")
    p.add_argument("--fly-only", action="store_true", help="fly the missing cells, write no tables")
    p.add_argument("--only", default=None, metavar="AGENT:SETTING,...",
                   help="fly only these cells (e.g. non-episodic-belief:n1-w6); settings " +
                        ", ".join(s.name for s in SETTINGS))
    p.add_argument("--flights", type=int, default=None,
                   help=f"flights per seed (default {EPISODIC_FLIGHTS} episodic, {NON_EPISODIC_FLIGHTS} non-episodic)")
    p.add_argument("--marker", default="agents_flight", help="the markers in --doc the tables go between")
    p.add_argument("--doc", type=Path, default=ROOT / "docs" / "agents.md")
    p.add_argument("--figure", type=Path, default=FIGURE)
    args = p.parse_args(argv)
    only = None if args.only is None else {tuple(c.split(":")) for c in args.only.split(",")}
    if not args.report:
        for a, s, seed in cells():
            if only is not None and (a.name, s.name) not in only:
                continue
            folder = args.out / a.name / s.name / f"seed{seed}"
            if (folder / "evaluation.json").exists():
                continue
            folder.mkdir(parents=True, exist_ok=True)
            res = fly_cell(a, s, seed, folder, args.flights)
            sm = res["summary"]
            print(f"{a.name} {s.name} seed {seed}: {sm['flights']} flights, {sm['moves']} moves, {sm['finds']} finds, "
                  f"{res['wall_s']:.0f} s", flush=True)
    if not args.fly_only:
        command = " ".join([".venv/bin/python bench/agents_flight.py", "--out", _rel(args.out)]
                           + ([] if args.only is None else ["--only", args.only])
                           + ([] if args.flights is None else ["--flights", str(args.flights)])
                           + ([] if args.figure == FIGURE else ["--figure", _rel(args.figure)])
                           + ([] if args.marker == "agents_flight" else ["--marker", args.marker]))
        write_report(load(args.out), args.doc, args.figure, args.out, args.marker, command)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
