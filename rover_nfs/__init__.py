"""rover-nfs: routes around static obstacles for ArduPilot rovers, and their MAVLink upload.

Layout, in layers: each imports only the layers before it (``tests/test_layers.py`` checks it).

- :mod:`rover_nfs.errors`: the errors raised on purpose, one tree, each with its kind (and
  :mod:`rover_nfs.text`: numbers as output shows them).
- :mod:`rover_nfs.geodesy`: local east/north metres ⇄ WGS84 (``LocalFrame``).
- :mod:`rover_nfs.geometry`: convex obstacles, inflation by clearance, blocked-segment tests,
  the spatial index.
- :mod:`rover_nfs.maps`: the ``Map`` model and its file formats (with :mod:`rover_nfs.examples`,
  the built-in maps, and :mod:`rover_nfs.testing`, generated fields).
- :mod:`rover_nfs.planning`: Next First Search, the exact visibility-graph planner, ``Route``.
- :mod:`rover_nfs.mission`: missions, fences, rally points, their files and read-back
  verification (with :mod:`rover_nfs.plotting`, pictures of maps, routes and tracks).
- :mod:`rover_nfs.protocol`: the MAVLink mission transfer as a sans-I/O state machine.
- :mod:`rover_nfs.link`: pymavlink connections, finding the vehicle, driving the transfers.
- :mod:`rover_nfs.run`: a field run: the run sequencer (sans-I/O), position checks, the loop
  that drives it, ``FieldRun``.
- :mod:`rover_nfs.cli`: the ``rover-nfs`` command, the only part that prints.

The simulated rover is the separate package :mod:`sitl`.

The top-level API is the command line's: :func:`load_map` takes a file or ``example:NAME``
as ``MAP`` does, :func:`plan`, :func:`plan_tour` (several goals) and :func:`prepare` plan
with :data:`DEFAULT_CLEARANCE_M` as ``rover-nfs plan`` does, only the package's errors are
raised, and every ``save_*`` takes the object first, then the path.
"""

from rover_nfs.errors import (
    ErrorKind,
    InputError,
    LinkError,
    MapError,
    NoRouteError,
    RoverNfsError,
)
from rover_nfs.examples import load_map
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps import save_map
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.planning import (
    DEFAULT_CLEARANCE_M,
    Planner,
    PreparedMap,
    Tour,
    plan,
    plan_tour,
    prepare,
)
from rover_nfs.planning.route import ExactTrace, NfsTrace, Route

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_CLEARANCE_M",
    "ErrorKind",
    "ExactTrace",
    "GeoOrigin",
    "InputError",
    "LinkError",
    "LocalFrame",
    "Map",
    "MapError",
    "NfsTrace",
    "NoRouteError",
    "Obstacle",
    "Planner",
    "PreparedMap",
    "Route",
    "RoverNfsError",
    "Tour",
    "__version__",
    "load_map",
    "plan",
    "plan_tour",
    "prepare",
    "save_map",
]
