"""The one-way package rule of docs/architecture.md, held by reading every import with `ast`.

Layers (an arrow means "may import"):

    protocol  <-  flightsim  <-  autopilot
    protocol  <-  introspection
    protocol, flightsim (not the JSBSim model), introspection  <-  learner
    everything  <-  xdrone (the CLI), which nothing imports

`learner` and `introspection` reach the vehicle only over MAVLink, so neither imports
`autopilot`. Within the project no two modules may import each other, directly or through
others (imports under `if TYPE_CHECKING:` count too: a cycle in the types is a cycle in the design).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("protocol", "flightsim", "autopilot", "introspection", "learner", "xdrone")
ALLOWED: dict[str, set[str]] = {
    "protocol": set(),
    "flightsim": {"protocol"},
    "autopilot": {"protocol", "flightsim"},
    "introspection": {"protocol"},
    "learner": {"protocol", "flightsim", "introspection"},
    "xdrone": {"protocol", "flightsim", "autopilot", "introspection", "learner"},
}
FORBIDDEN_MODULES: dict[str, tuple[str, ...]] = {
    # The learner trains on the grid world and flies over MAVLink: JSBSim is the vehicle's business.
    "learner": ("flightsim.f450",),
}
MAX_LINES = 450
MAX_VEHICLE_LINES = 400


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path) -> set[str]:
    """Every project module `name` imports (absolute and relative, at any depth of the file)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base if is_pkg else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            # `from pkg import sub` may name a submodule: count it as an import of that module.
            found.update(f"{mod}.{alias.name}" for alias in node.names)
    return {m for m in found if m.split(".")[0] in PACKAGES}


MODULES = _modules()
GRAPH = {name: {m for m in _imports(name, path) if m in MODULES and m != name} for name, path in MODULES.items()}
RAW = {name: _imports(name, path) for name, path in MODULES.items()}


def test_the_packages_exist() -> None:
    """The rule below reads real code: each layer has modules."""
    for pkg in PACKAGES:
        assert any(m == pkg or m.startswith(pkg + ".") for m in MODULES), f"package {pkg} has no modules"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_follow_the_one_way_rule(module: str) -> None:
    """A module imports only from its own package and the layers below it."""
    pkg = module.split(".")[0]
    bad = sorted(m for m in RAW[module] if m.split(".")[0] not in ALLOWED[pkg] | {pkg})
    assert not bad, f"{module} imports {bad} against the one-way rule (docs/architecture.md)"
    banned = sorted(m for m in RAW[module] for f in FORBIDDEN_MODULES.get(pkg, ()) if m == f or m.startswith(f + "."))
    assert not banned, f"{module} imports {banned}, which its package must not know"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles() -> None:
    """No two project modules depend on each other, directly or through others."""
    # Importing `pkg.sub` runs `pkg/__init__.py` too, so a package's __init__ counts as a module.
    assert _cycles(GRAPH) == []


def test_the_cycle_finder_finds_cycles() -> None:
    """The check above can fail: a made-up a -> b -> c -> a is reported."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_modules_stay_small() -> None:
    """No module over 450 lines, and the Vehicle facade at most 400."""
    sizes = {name: len(path.read_text().splitlines()) for name, path in MODULES.items()}
    big = {n: s for n, s in sizes.items() if s > MAX_LINES}
    assert not big, f"modules over {MAX_LINES} lines: {big}"
    assert sizes["autopilot.vehicle"] <= MAX_VEHICLE_LINES
