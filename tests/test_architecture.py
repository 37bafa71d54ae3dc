"""The one-way package rule of docs/architecture.md, held by reading every import with `ast`.

Layers (an arrow means "may import"):

    protocol  <-  flightsim  <-  autopilot
    protocol  <-  introspection
    protocol  <-  mavclient (the ground side of the MAVLink link)
    protocol  <-  linkfaults (the link-fault relay)
    protocol, flightsim (not the JSBSim model), introspection, mavclient  <-  learner
    everything  <-  xdrone (the CLI), which nothing imports

Inside `learner` the subpackages are layers too, each importing only those before it:
task < dqn < estimates < batched < flight < experiments (its top-level modules, such as
`learner.policy`, the import path saved inside every model file, sit below them all).

`learner` and `introspection` reach the vehicle only over MAVLink, so neither imports
`autopilot`. Within the project no two modules may import each other, directly or through
others (imports under `if TYPE_CHECKING:` count too: a cycle in the types is a cycle in the design).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("protocol", "flightsim", "autopilot", "introspection", "mavclient", "linkfaults", "learner", "xdrone")
ALLOWED: dict[str, set[str]] = {
    "protocol": set(),
    "flightsim": {"protocol"},
    "autopilot": {"protocol", "flightsim"},
    "introspection": {"protocol"},
    "mavclient": {"protocol"},
    "linkfaults": {"protocol"},
    "learner": {"protocol", "flightsim", "introspection", "mavclient"},
    "xdrone": {"protocol", "flightsim", "autopilot", "introspection", "mavclient", "linkfaults", "learner"},
}
LEARNER_LAYERS = ("task", "dqn", "estimates", "batched", "flight", "experiments")
MAX_TOP_LEVEL = {"learner": 8, "autopilot": 16}
MAX_FOLDER = 16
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


def _learner_layer(module: str) -> int:
    """The rank of a learner module: its subpackage's place in LEARNER_LAYERS, -1 for the top level."""
    parts = module.split(".")
    if len(parts) > 2 or (len(parts) == 2 and parts[1] in LEARNER_LAYERS):
        return LEARNER_LAYERS.index(parts[1])
    return -1


def test_every_learner_folder_is_a_layer() -> None:
    """A new learner subpackage has to be given its place in the layers."""
    folders = {p.parent.name for p in (ROOT / "learner").glob("*/__init__.py")}
    assert folders == set(LEARNER_LAYERS), folders ^ set(LEARNER_LAYERS)


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith("learner.")))
def test_learner_layers_import_downwards(module: str) -> None:
    """No learner module imports one of a later layer (task < dqn < estimates < batched < flight < experiments)."""
    mine = _learner_layer(module)
    up = sorted(m for m in GRAPH[module] if m.startswith("learner.") and _learner_layer(m) > mine)
    assert not up, f"{module} (layer {LEARNER_LAYERS[mine] if mine >= 0 else 'top'}) imports later layers: {up}"


def test_the_layer_rule_can_fail() -> None:
    """The rank above orders real names: flight is above task, and the top level below both."""
    assert _learner_layer("learner.flight.pilot") > _learner_layer("learner.task.search_env") > _learner_layer("learner.policy")


def _module_files(folder: Path) -> list[Path]:
    return [p for p in folder.glob("*.py") if p.name != "__init__.py"]


def test_folders_stay_small() -> None:
    """At most 8 modules at learner's top level, 16 at autopilot's, and no folder of ours over 16."""
    for pkg, cap in MAX_TOP_LEVEL.items():
        n = len(_module_files(ROOT / pkg))
        assert n <= cap, f"{pkg}/ holds {n} top-level modules (at most {cap})"
    big = {}
    for pkg in PACKAGES:
        for folder in [ROOT / pkg, *[p.parent for p in (ROOT / pkg).rglob("__init__.py")]]:
            n = len(_module_files(folder))
            if n > MAX_FOLDER:
                big[str(folder.relative_to(ROOT))] = n
    assert not big, f"folders over {MAX_FOLDER} modules: {big}"


def _private_imports(path: Path) -> list[str]:
    """`from a.b import _name` of a project module (a module's own private names stay its own)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PACKAGES:
            out += [f"{node.module}.{a.name}" for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
    return out


def test_no_module_imports_another_modules_private_names() -> None:
    """A name starting with _ is its module's own: nothing of ours imports one from elsewhere."""
    found = {name: _private_imports(path) for name, path in MODULES.items()}
    found = {k: v for k, v in found.items() if v}
    assert not found, found
