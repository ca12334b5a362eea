"""Built-in example maps, shipped with the package, and :func:`load_map`, which takes a map
file or an example's name: what ``rover_nfs.load_map`` and every command's ``MAP`` argument
read.

- ``paper``: the two-obstacle scene of the paper's figures 5–9, scaled to a 100 m leg
  (NFS's route is S-5-6-2-D).
- ``field``: a 30-obstacle field of rotated crates and sheds, about 230 m across.

Both carry a geographic origin at ArduPilot SITL's default home, so they can be turned into
missions and uploaded to a simulated rover as they are.
"""

from __future__ import annotations

import json
import os
from importlib import resources

from rover_nfs.errors import MapError
from rover_nfs.maps.io import load_map as load_map_file
from rover_nfs.maps.local_json import parse_local_json
from rover_nfs.maps.model import Map

__all__ = ["EXAMPLES", "EXAMPLE_PREFIX", "load_example", "load_map"]

#: Example name → file name inside this package.
EXAMPLES = {"paper": "paper-two-obstacles.json", "field": "field.json"}

#: How a built-in example is named instead of a file: ``example:field``.
EXAMPLE_PREFIX = "example:"


def load_example(name: str) -> Map:
    """The built-in example map ``name`` (see :data:`EXAMPLES`)."""
    if name not in EXAMPLES:
        choices = ", ".join(f"{EXAMPLE_PREFIX}{n}" for n in sorted(EXAMPLES))
        raise MapError(f"no built-in example named {name!r}; choose one of {choices}")
    text = resources.files(__name__).joinpath(EXAMPLES[name]).read_text(encoding="utf-8")
    return parse_local_json(json.loads(text), source=f"{EXAMPLE_PREFIX}{name}")


def load_map(source: str | os.PathLike[str], *, format: str | None = None) -> Map:
    """The map in file ``source``, or the built-in example ``source`` names as
    ``example:NAME`` (``example:paper``, ``example:field``).

    >>> len(load_map("example:field").obstacles)
    30

    Files are read by :func:`rover_nfs.maps.load_map` (``format`` as there); every failure
    is a :class:`MapError`.
    """
    if isinstance(source, str) and source.startswith(EXAMPLE_PREFIX):
        return load_example(source[len(EXAMPLE_PREFIX):])
    return load_map_file(source, format=format)
