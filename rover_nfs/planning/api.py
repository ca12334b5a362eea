"""``plan()``: one call for every planner, with endpoint checks and the NFS fallback."""

from __future__ import annotations

import contextlib
import enum
from collections.abc import Sequence

from rover_nfs.errors import InputError, MapError, NoRouteError
from rover_nfs.maps.model import Map
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.clearance import DEFAULT_CLEARANCE_M, check_clearance_m
from rover_nfs.planning.exact import plan_exact
from rover_nfs.planning.nfs import NfsFailure, plan_nfs
from rover_nfs.planning.refine import LOOK_BACK_DESTINATIONS, plan_nfs_improved
from rover_nfs.planning.route import (
    ExactTrace,
    NfsTrace,
    Route,
    drop_redundant_points,
    path_length_m,
)
from rover_nfs.planning.scene import PreparedMap, prepare
from rover_nfs.text import short_number

__all__ = ["Planner", "plan", "point_or_map"]


class Planner(enum.StrEnum):
    """The planners :func:`plan` offers."""

    #: NFS with a bounded look-back, pulled taut, with a reverse pass and re-routing among the
    #: obstacles met (see :mod:`rover_nfs.planning.refine`)
    NFS = "nfs"
    NFS_PAPER = "nfs-paper"  #: NFS exactly as the paper describes it
    EXACT = "exact"  #: the true shortest route (visibility graph, A*)

    @classmethod
    def parse(cls, value: str | Planner) -> Planner:
        """The planner named ``value``; :class:`InputError` listing the choices otherwise.

        >>> Planner.parse("exact")
        <Planner.EXACT: 'exact'>
        >>> Planner.parse("fast")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        rover_nfs.errors.InputError: planner: ... choose one of 'nfs', 'nfs-paper', 'exact' ...
        """
        try:
            return cls(value)
        except ValueError:
            choices = ", ".join(repr(p.value) for p in cls)
            raise InputError(f"unknown planner; choose one of {choices}", field="planner",
                             value=value) from None


def point_or_map(value: Sequence[float] | None, name: str, fallback: XY | None) -> XY:
    """``value`` as a point ``(x, y)``, or ``fallback`` (the map's own) when it is ``None``;
    :class:`MapError` naming ``name`` when neither is a point of two numbers."""
    chosen = value if value is not None else fallback
    if chosen is None:
        raise MapError(f"no {name} given, and the map has none", field=name)
    try:
        if len(chosen) != 2:
            raise ValueError
        return (float(chosen[0]), float(chosen[1]))
    except (TypeError, ValueError):  # not a pair, or not of numbers
        raise MapError(f"{name} must be a point (x, y) of two numbers", field=name,
                       value=chosen) from None


def plan(
    map_: Map | PreparedMap,
    start: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
    *,
    planner: str | Planner = Planner.NFS,
    clearance_m: float | None = None,
    fallback: bool = True,
) -> Route:
    """Plan a route from ``start`` to ``goal`` (local metres) around the map's obstacles.

    Parameters
    ----------
    map_
        A :class:`Map`, or a :class:`PreparedMap` from :func:`prepare` to reuse across queries.
    start, goal
        ``(x, y)`` in metres; default to the map's own start and goal.
    planner
        ``"nfs"`` (default), ``"nfs-paper"`` or ``"exact"``.
    clearance_m
        Distance every leg keeps from every obstacle and from the boundary (default
        :data:`~rover_nfs.planning.DEFAULT_CLEARANCE_M`, 1 m, as ``rover-nfs plan``; with a
        prepared map, the clearance it was prepared with, which this must match if given).
    fallback
        When NFS gives up (a cycle, or both detours leave the boundary), plan with the exact
        planner instead and record it in ``route.trace.fallback``. With ``False`` the failure
        is raised as :class:`NoRouteError`.

    Raises
    ------
    NoRouteError
        The start or goal is inside an obstacle or outside the boundary, or the goal is cut off.
    MapError
        No start/goal given and the map has none.
    InputError
        An unknown planner, or a clearance that is not a finite number >= 0 (or differs from
        the one a prepared map was prepared with); the message lists the valid choices.
    """
    chosen = Planner.parse(planner)
    if isinstance(map_, PreparedMap):
        if clearance_m is not None and check_clearance_m(clearance_m) != map_.clearance_m:
            raise InputError(
                f"the map was prepared with clearance_m={short_number(map_.clearance_m, 6)}: "
                "prepare it again with this clearance, or leave clearance_m out",
                field="clearance_m", value=clearance_m)
        prepared = map_
    else:
        prepared = prepare(map_, DEFAULT_CLEARANCE_M if clearance_m is None else clearance_m)
    s = point_or_map(start, "start", prepared.map.start)
    d = point_or_map(goal, "goal", prepared.map.goal)
    prepared.check_endpoint("start", s)
    prepared.check_endpoint("goal", d)

    def route(points: tuple[XY, ...], trace: NfsTrace | ExactTrace) -> Route:
        # Every planner's route passes here. A corner the route runs straight through (two
        # obstacle corners on one line, a node reached twice) is no turn: it would only be
        # one more mission item and a corner in the printed route. The trace keeps the
        # planner's own points.
        return Route(points=drop_redundant_points(points), planner=chosen.value,
                     clearance_m=prepared.clearance_m, trace=trace,
                     warnings=tuple(prepared.warnings), changes=tuple(prepared.changes))

    if chosen is Planner.EXACT:
        upper_bound_m = None
        with contextlib.suppress(NfsFailure):
            upper_bound_m = _nfs_route_length(prepared, s, d)
        try:
            result = plan_exact(prepared.exact_scene, s, d, upper_bound_m=upper_bound_m)
        except NoRouteError:
            if upper_bound_m is None:
                raise
            # A bound from a valid route can never hide the optimum; searching once more
            # without it only guards against that promise being broken by rounding.
            result = plan_exact(prepared.exact_scene, s, d)
        return route(result.points, result.trace)

    scene = prepared.nfs_scene
    try:
        if scene.obstacle_containing(s) or scene.obstacle_containing(d):
            raise NfsFailure("the start or goal lies inside the convex hull of merged obstacles")
        improved = chosen is Planner.NFS
        nfs = plan_nfs_improved(scene, s, d) if improved else plan_nfs(scene, s, d)
    except NfsFailure as failure:
        if not fallback:
            raise NoRouteError(f"NFS gave up: {failure.reason}") from None
        exact = plan_exact(prepared.exact_scene, s, d)
        trace = NfsTrace(
            steps=failure.steps,
            fallback=Planner.EXACT.value,
            fallback_reason=failure.reason,
            segment_queries=failure.queries,
        )
        return route(exact.points, trace)
    return route(nfs.points, nfs.trace)


def _nfs_route_length(prepared: PreparedMap, start: XY, goal: XY) -> float:
    """Length of NFS's taut route (with ``nfs``'s look-back: any valid route bounds the
    search, and the paper's rule costs a long route quadratic work): valid on the exact view
    too (hulls contain the true shapes), so an upper bound for the exact search."""
    scene = prepared.nfs_scene
    if scene.obstacle_containing(start) or scene.obstacle_containing(goal):
        raise NfsFailure("endpoint inside a merged hull")
    return path_length_m(plan_nfs(scene, start, goal, shortcut=True,
                                  look_back=LOOK_BACK_DESTINATIONS).points)

