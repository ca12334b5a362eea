"""The package's layers, enforced: a module imports only the layers before its own, the pure
cores import no clock, socket, thread or process, and the simulated rover borrows nothing from
the ground side but the map model and its readers.

The imports are read from the source (``ast``), not from ``sys.modules``, so a lazy import
inside a function counts as much as one at the top. The same order is stated in
``rover_nfs/__init__.py`` and the README's layout section; a test keeps the three the same.
"""

from __future__ import annotations

import ast
import functools
import re
from collections.abc import Iterable, Mapping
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
        "sitl.mission_server",
        "sitl.navigation", "sitl.vehicle", "sitl.kinematics", "sitl.mission_items",
        "sitl.geofence", "sitl.params")
IMPURE_MODULES = ("time", "socket", "selectors", "threading", "subprocess", "multiprocessing",
                  "asyncio", "concurrent")

#: What ``sitl`` may take from the ground side: the map model and the readers of map files.
SITL_ALLOWED = ("rover_nfs.maps.model", "rover_nfs.maps.io", "rover_nfs.maps", "rover_nfs.examples")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def sources(packages: Iterable[str] = ("rover_nfs", "sitl")) -> dict[str, str]:
    return {module_name(p): p.read_text(encoding="utf-8")
            for package in packages for p in sorted((ROOT / package).rglob("*.py"))}


def imports(source: str) -> list[str]:
    """Every module ``source`` imports by absolute name (relative imports are not used)."""
    return list(_imports(source))


@functools.cache  # each test parses the whole tree twice: once is enough for the suite
def _imports(source: str) -> tuple[str, ...]:
    names: list[str] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module)
    return tuple(names)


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


def test_the_package_and_the_readme_state_the_same_order() -> None:
    init = (ROOT / "rover_nfs" / "__init__.py").read_text(encoding="utf-8")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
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
