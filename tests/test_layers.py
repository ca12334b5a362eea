"""The package's layers, enforced: a module imports only the layers before its own, the pure
cores import no clock, socket, thread or process, and the simulated rover borrows nothing from
the ground side but the map model and its readers.

The imports are read from the source (``ast``), not from ``sys.modules``, so a lazy import
inside a function counts as much as one at the top. The same order is stated in
``rover_nfs/__init__.py`` and the README's layout section; a test keeps the three the same.

No module imports itself through others (:func:`import_circles`). An import under ``if
TYPE_CHECKING:`` counts too: it runs for mypy and the docs, and a module that names another's
type for its own signatures is bound to it as much as one that calls it. Importing ``a.b``
runs package ``a``'s ``__init__`` first; that implicit step is no edge (every package that
re-exports its modules would be a circle), an explicit ``from a import name`` is.
"""

from __future__ import annotations

import ast
import functools
import itertools
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: The layers of ``rover_nfs``, lowest first: each may import only those before it.
LAYERS = ("errors", "interrupts", "text", "geodesy", "geometry", "maps", "examples", "testing",
          "planning", "mission", "plotting", "protocol", "link", "run", "cli")
#: The package itself (its re-exports) stands after these, before the rest.
PACKAGE_AFTER = "planning"

#: Modules that must stay pure: no clock, no sockets, no threads, no processes.
PURE = ("rover_nfs.geometry", "rover_nfs.planning", "rover_nfs.protocol",
        "rover_nfs.run.sequencer", "rover_nfs.run.progress", "rover_nfs.run.telemetry",
        "rover_nfs.run.goals", "rover_nfs.mission.through", "sitl.mission_server",
        "sitl.navigation", "sitl.vehicle", "sitl.kinematics", "sitl.mission_items",
        "sitl.geofence", "sitl.params", "sitl.modes", "sitl.commands", "sitl.vocabulary")
IMPURE_MODULES = ("time", "socket", "selectors", "threading", "subprocess", "multiprocessing",
                  "asyncio", "concurrent")

#: What ``sitl`` may take from the ground side: the map model and the readers of map files,
#: and the model of how ArduPilot Rover blends a corner (checked against ArduPilot SITL, not
#: against rover-nfs), which the simulated rover drives as Rover does.
SITL_ALLOWED = ("rover_nfs.maps.model", "rover_nfs.maps.io", "rover_nfs.maps", "rover_nfs.examples",
                "rover_nfs.planning.corner_model")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def sources(packages: Iterable[str] = ("rover_nfs", "sitl")) -> dict[str, str]:
    return {module_name(p): p.read_text(encoding="utf-8")
            for package in packages for p in sorted((ROOT / package).rglob("*.py"))}


@functools.cache
def _import_statements(source: str) -> tuple[tuple[str | None, tuple[str, ...]], ...]:
    """Each absolute import of ``source``: (``None``, names) for ``import names``, (module,
    names) for ``from module import names``. Parsed once per text: the mutation tests ask
    again for every module they leave alone."""
    found: list[tuple[str | None, tuple[str, ...]]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.append((None, tuple(alias.name for alias in node.names)))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.module, tuple(alias.name for alias in node.names)))
    return tuple(found)


def imports(source: str) -> list[str]:
    """Every module ``source`` imports by absolute name (relative imports are not used)."""
    names: list[str] = []
    for module, imported in _import_statements(source):
        names += imported if module is None else [module]
    return names


def imported_modules(source: str, known: Iterable[str]) -> set[str]:
    """The modules of ``known`` that ``source`` imports: ``from package import module`` names
    the module, ``from module import name`` the module."""
    modules = set(known)
    found: set[str] = set()
    for module, names in _import_statements(source):
        for name in names:
            full = name if module is None else f"{module}.{name}"
            if full in modules:
                found.add(full)
            elif module in modules:
                found.add(module)
    return found


def import_graph(modules: Mapping[str, str]) -> dict[str, set[str]]:
    """Each module of ``modules`` (name to source) → the others of them it imports."""
    return {module: imported_modules(source, modules) - {module}
            for module, source in modules.items()}


def import_circles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """Every circle of imports in ``graph``, one per strongly connected group of modules, each
    as a path that starts and ends at its smallest name (``[a, b, a]``: a imports b, b
    imports a), sorted. Tarjan's algorithm, iterative: a deep import chain needs no recursion
    limit."""
    known = set(graph)
    edges = {module: sorted(set(targets) & known) for module, targets in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[set[str]] = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            module, targets = work[-1]
            target = next(targets, None)
            if target is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[module])
                if low[module] == index[module]:
                    group = set()
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        group.add(member)
                        if member == module:
                            break
                    if len(group) > 1:
                        groups.append(group)
            elif target not in index:
                index[target] = low[target] = len(index)
                stack.append(target)
                on_stack.add(target)
                work.append((target, iter(edges[target])))
            elif target in on_stack:
                low[module] = min(low[module], index[target])
    return sorted(_circle_through(group, edges) for group in groups)


def _circle_through(group: set[str], edges: Mapping[str, Sequence[str]]) -> list[str]:
    """A shortest path from the group's smallest module back to itself, within the group."""
    start = min(group)
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following: list[str] = []
        for module in frontier:
            for target in edges[module]:
                if target == start:
                    path = [module]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [*reversed(path), start]
                if target in group and target not in came_from:
                    came_from[target] = module
                    following.append(target)
        frontier = following
    raise AssertionError(f"{sorted(group)} is no circle")


def layer_of(module: str) -> int | None:
    """The rank of ``module``'s layer (``None``: not in ``rover_nfs``)."""
    parts = module.split(".")
    if parts[0] != "rover_nfs":
        return None
    if len(parts) == 1:
        return LAYERS.index(PACKAGE_AFTER) + 1  # the package's own re-exports
    name = parts[1]
    if name not in LAYERS:
        raise AssertionError(f"{module} is in no layer: add {name!r} to LAYERS")
    rank = LAYERS.index(name)
    return rank + 1 if rank > LAYERS.index(PACKAGE_AFTER) else rank


def violations(modules: Mapping[str, str]) -> list[str]:
    """Everything that breaks the rules, one line each."""
    found: list[str] = []
    for module, source in sorted(modules.items()):
        imported = imports(source)
        rank = layer_of(module)
        for name in imported:
            if rank is not None and module != "rover_nfs":
                target = layer_of(name)
                if target is not None and target > rank:
                    found.append(f"{module} imports {name}, a higher layer")
            if module.startswith("sitl") and name.startswith("rover_nfs") and not any(
                    name == allowed for allowed in SITL_ALLOWED):
                found.append(f"{module} imports {name}: sitl may use only the map model "
                             "and readers")
        if any(module == pure or module.startswith(pure + ".") for pure in PURE):
            for name in imported:
                if name.split(".")[0] in IMPURE_MODULES:
                    found.append(f"{module} imports {name}, but it must stay pure")
    return found


def test_the_tree_keeps_its_layers() -> None:
    assert violations(sources()) == []


@pytest.mark.parametrize("module, added, expected", [
    ("rover_nfs.geometry.index", "from rover_nfs.link import connect",
     "rover_nfs.geometry.index imports rover_nfs.link, a higher layer"),
    ("rover_nfs.maps.model", "import rover_nfs.planning.nfs",
     "rover_nfs.maps.model imports rover_nfs.planning.nfs, a higher layer"),
    ("rover_nfs.protocol.transfer", "def f():\n    import time\n",
     "rover_nfs.protocol.transfer imports time, but it must stay pure"),
    ("rover_nfs.run.sequencer", "from time import monotonic",
     "rover_nfs.run.sequencer imports time, but it must stay pure"),
    ("rover_nfs.mission.build", "from rover_nfs.cli.main import main",
     "rover_nfs.mission.build imports rover_nfs.cli.main, a higher layer"),
    ("sitl.vehicle", "from rover_nfs.geodesy import LocalFrame",
     "sitl.vehicle imports rover_nfs.geodesy: sitl may use only the map model and readers"),
    ("sitl.navigation", "import threading",
     "sitl.navigation imports threading, but it must stay pure"),
])
def test_a_broken_rule_is_caught(module: str, added: str, expected: str) -> None:
    tree = sources()
    assert violations(tree) == []
    tree[module] += "\n" + added + "\n"
    assert violations(tree) == [expected]


def test_no_module_imports_itself_through_others() -> None:
    circles = import_circles(import_graph(sources()))
    assert circles == [], "import circles: " + "; ".join(" -> ".join(c) for c in circles)


@pytest.mark.parametrize("module, added, imported", [
    ("rover_nfs.link.loop", "from rover_nfs.link.vehicle import VehicleLink",
     "rover_nfs.link.vehicle"),
    ("rover_nfs.errors", "def f():\n    import rover_nfs.cli.exit_codes\n",
     "rover_nfs.cli.exit_codes"),
    ("sitl.codec", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
     "    from sitl.vehicle import Vehicle\n", "sitl.vehicle"),
    ("sitl.vocabulary", "from sitl import modes", "sitl.modes"),
])
def test_an_import_circle_is_caught(module: str, added: str, imported: str) -> None:
    tree = sources()
    assert import_circles(import_graph(tree)) == []
    tree[module] += "\n" + added + "\n"
    graph = import_graph(tree)
    circles = import_circles(graph)
    assert len(circles) == 1, circles
    circle = circles[0]
    steps = list(itertools.pairwise(circle))
    # A real way round, closed, and through the import added (the tree had no circle).
    assert circle[0] == circle[-1] and all(b in graph[a] for a, b in steps), circle
    assert (module, imported) in steps, circle


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
    ({"a": {"b"}, "b": {"a"}}, [["a", "b", "a"]]),
    ({"c": {"a"}, "a": {"b"}, "b": {"c"}, "d": {"a"}}, [["a", "b", "c", "a"]]),
    ({"a": {"b", "x"}, "b": {"a"}, "x": {"y"}, "y": {"x"}, "z": {"z"}},
     [["a", "b", "a"], ["x", "y", "x"]]),
    ({"a": {"b", "d"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "d", "a"]]),
    ({"a": {"outside"}}, []),
])
def test_the_circle_finder_on_small_graphs(graph: dict[str, set[str]],
                                           expected: list[list[str]]) -> None:
    assert import_circles(graph) == expected


def test_the_circle_finder_follows_a_long_chain_without_recursion() -> None:
    chain = {f"m{i:05}": {f"m{i + 1:05}"} for i in range(5000)}
    chain["m05000"] = {"m00000"}
    (circle,) = import_circles(chain)
    assert len(circle) == 5002 and circle[0] == circle[-1] == "m00000"


def test_the_package_and_the_readme_state_the_same_order() -> None:
    init = (ROOT / "rover_nfs" / "__init__.py").read_text(encoding="utf-8")
    readme = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    stated = ("errors", "geodesy", "geometry", "maps", "planning", "mission", "protocol",
              "link", "run", "cli")
    assert tuple(n for n in LAYERS if n in stated) == stated

    def order_in(text: str) -> list[str]:
        found = {name: re.search(rf"\b{name}\b", text) for name in stated}
        missing = [name for name, match in found.items() if match is None]
        assert not missing, f"not stated: {missing}"
        return sorted(stated, key=lambda name: found[name].start())  # type: ignore[union-attr]

    layout = readme[readme.index("Layout"):]
    assert order_in(layout) == list(stated)
    assert order_in(init[:init.index('"""', 3)]) == list(stated)
