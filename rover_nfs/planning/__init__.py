"""Planning: Next First Search, the exact visibility-graph planner, and the ``Route`` result.

:func:`plan` is the one entry point (:func:`plan_tour` for several goals; its
``order="shortest"`` comes from :mod:`.leg_lengths` and :mod:`.order`); :func:`prepare`
inflates and indexes a map once so that many queries can reuse it. They plan with
:data:`DEFAULT_CLEARANCE_M` unless told otherwise, as every ``rover-nfs`` command and
``FieldRun`` do.
"""

from rover_nfs.planning.api import Planner, plan
from rover_nfs.planning.clearance import DEFAULT_CLEARANCE_M, check_clearance_m
from rover_nfs.planning.route import (
    ExactTrace,
    NfsStep,
    NfsTrace,
    Route,
    TourTrace,
    path_length_m,
)
from rover_nfs.planning.scene import PreparedMap, prepare
from rover_nfs.planning.tour import Leg, Tour, UnreachableGoal, plan_tour

__all__ = [
    "DEFAULT_CLEARANCE_M",
    "ExactTrace",
    "Leg",
    "NfsStep",
    "NfsTrace",
    "Planner",
    "PreparedMap",
    "Route",
    "Tour",
    "TourTrace",
    "UnreachableGoal",
    "check_clearance_m",
    "path_length_m",
    "plan",
    "plan_tour",
    "prepare",
]
