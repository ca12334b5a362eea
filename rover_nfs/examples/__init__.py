"""Built-in example maps, shipped with the package.

- ``paper``: the two-obstacle scene of the paper's figures 5–9, scaled to a 100 m leg
  (NFS's route is S-5-6-2-D).
- ``field``: a 25-obstacle field of rotated crates and sheds, about 230 m across.

Both carry a geographic origin at ArduPilot SITL's default home, so they can be turned into
missions and uploaded to a simulated rover as they are.
"""

from __future__ import annotations

from importlib import resources

from rover_nfs.maps.model import Map

__all__ = ["EXAMPLES", "EXAMPLE_PREFIX", "load_example"]

#: Example name → file name inside this package.
EXAMPLES = {"paper": "paper-two-obstacles.json", "field": "field.json"}

#: How the CLI names a built-in example instead of a file: ``example:field``.
EXAMPLE_PREFIX = "example:"


def load_example(name: str) -> Map:
    """The built-in example map ``name`` (see :data:`EXAMPLES`)."""
    from rover_nfs.errors import MapError
    from rover_nfs.maps.local_json import parse_local_json

    if name not in EXAMPLES:
        choices = ", ".join(sorted(EXAMPLES))
        raise MapError(f"no built-in example named {name!r}; choose one of {choices}")
    import json

    text = resources.files(__name__).joinpath(EXAMPLES[name]).read_text(encoding="utf-8")
    return parse_local_json(json.loads(text), source=f"{EXAMPLE_PREFIX}{name}")
