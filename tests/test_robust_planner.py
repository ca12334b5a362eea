"""Planner properties on seeded random maps of touching, collinear and overlapping obstacles.

For every query, each planner either returns a route that keeps the clearance (checked
independently with shapely) or raises :class:`NoRouteError`; the planners agree on whether a
route exists; ``nfs`` is never longer than ``nfs-paper`` (its look-back can make it longer on
long routes; these are short) and never shorter than ``exact``; and when NFS gives up,
``route.trace`` says so and why. Every query runs under a wall-clock guard, so a planner that
loops fails the test with the query that hung instead of stalling the suite.

``benchmarks/planner_soak.py`` runs the same generator and checks on thousands of maps.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from types import FrameType

import numpy as np
import pytest
from planning_checks import assert_route_valid
from shapely.affinity import rotate, translate
from shapely.geometry import Polygon, box

from rover_nfs import InputError, Map, MapError, NoRouteError, Obstacle, plan, prepare
from rover_nfs.planning import NfsTrace
from rover_nfs.planning.scene import PreparedMap

PLANNERS = ("nfs", "nfs-paper", "exact")
CLEARANCES_M = (0.0, 0.5, 2.0)

#: How long one query may run before it counts as hung (s). Queries on these maps take
#: milliseconds; this only has to tell "slow" from "never ends".
QUERY_GUARD_S = 20.0

#: exact <= nfs holds to this (NFS's corners on merged hulls sit micrometres off the exact ones).
CORNER_SLACK_M = 1e-5

#: Side of the square field the generator fills (m).
FIELD_M = 60.0


# --- the generator -------------------------------------------------------------------------


def _grid_boxes(rng: np.random.Generator) -> list[Polygon]:
    """Boxes on a 5 m grid: neighbours share edges or corners, or overlap."""
    x0, y0 = (float(v) * 5.0 for v in rng.integers(0, 10, size=2))
    out = []
    for _ in range(int(rng.integers(1, 5))):
        w, h = (float(v) * 5.0 for v in rng.integers(1, 3, size=2))
        out.append(box(x0, y0, x0 + w, y0 + h))
        step = int(rng.integers(0, 4))
        if step == 0:
            x0 += w  # shares the east edge
        elif step == 1:
            y0 += h  # shares the north edge
        elif step == 2:
            x0, y0 = x0 + w, y0 + h  # shares a corner
        else:
            x0 += w / 2.0  # overlaps
    return out


def _collinear_row(rng: np.random.Generator) -> list[Polygon]:
    """Equal boxes in a row, edges on one line, gaps of 0 (touching) up to a few metres."""
    x, y = (float(v) for v in rng.uniform(0.0, FIELD_M * 0.6, size=2))
    size = float(rng.choice([1.0, 2.0, 4.0]))
    vertical = bool(rng.integers(0, 2))
    out = []
    for _ in range(int(rng.integers(2, 6))):
        out.append(box(x, y, x + size, y + size))
        # 1 and 4 m: exactly twice a clearance, so inflated neighbours just touch.
        gap = float(rng.choice([0.0, 0.5, 1.0, 1.0 + 1e-7, 3.0, 4.0]))
        if vertical:
            y += size + gap
        else:
            x += size + gap
    return out


def _rotated_rectangles(rng: np.random.Generator) -> list[Polygon]:
    """Rotated rectangles around one centre, so that they overlap."""
    cx, cy = (float(v) for v in rng.uniform(5.0, FIELD_M - 5.0, size=2))
    out = []
    for _ in range(int(rng.integers(1, 4))):
        w, h = (float(v) for v in rng.uniform(1.0, 10.0, size=2))
        rect = rotate(box(-w / 2, -h / 2, w / 2, h / 2), float(rng.uniform(0.0, 180.0)))
        dx, dy = (float(v) for v in rng.uniform(-2.0, 2.0, size=2))
        out.append(translate(rect, cx + dx, cy + dy))
    return out


def _triangle(rng: np.random.Generator) -> list[Polygon]:
    x, y = (float(v) for v in rng.uniform(0.0, FIELD_M - 8.0, size=2))
    while True:
        pts = [(x + float(a), y + float(b)) for a, b in rng.uniform(0.0, 8.0, size=(3, 2))]
        tri = Polygon(pts)
        if tri.area > 0.5:
            return [tri]


def _l_shape(rng: np.random.Generator) -> list[Polygon]:
    x, y = (float(v) for v in rng.integers(0, 10, size=2) * 5.0)
    a, t = float(rng.choice([6.0, 8.0, 10.0])), float(rng.choice([2.0, 3.0]))
    shape = Polygon([(x, y), (x + a, y), (x + a, y + t), (x + t, y + t), (x + t, y + a),
                     (x, y + a)])
    return [rotate(shape, float(rng.choice([0.0, 90.0, 180.0, 270.0])), origin="center")]


def _pocket(rng: np.random.Generator) -> list[Polygon]:
    """Three walls around a pocket, open on one side (or closed by a fourth, touching wall),
    with thin walls: routes into the pocket, and goals enclosed by touching obstacles."""
    x, y = (float(v) for v in rng.integers(0, 9, size=2) * 5.0)
    side, t = float(rng.choice([8.0, 10.0, 15.0])), float(rng.choice([0.05, 0.5, 1.0]))
    walls = [box(x, y, x + side, y + t), box(x + side - t, y, x + side, y + side),
             box(x, y + side - t, x + side, y + side)]
    if rng.random() < 0.3:
        walls.append(box(x, y, x + t, y + side))
    return walls


_KINDS = (_grid_boxes, _collinear_row, _rotated_rectangles, _triangle, _l_shape, _pocket)


def random_obstacle_map(seed: int) -> Map:
    """A seeded map of grid boxes, collinear rows, overlapping rotated rectangles, triangles,
    L-shapes and walled pockets in a 60 m field; a third of the maps have no boundary, a third
    a non-convex one."""
    rng = np.random.default_rng(seed)
    shapes: list[Polygon] = []
    for _ in range(int(rng.integers(1, 6))):
        shapes.extend(_KINDS[int(rng.integers(0, len(_KINDS)))](rng))
    boundary: Polygon | None
    kind = seed % 3
    if kind == 0:
        boundary = None
    elif kind == 1:
        boundary = box(-10.0, -10.0, FIELD_M + 10.0, FIELD_M + 10.0)
    else:  # an L-shaped field: part of the straight line between two corners leaves it
        boundary = Polygon([(-10, -10), (FIELD_M + 10, -10), (FIELD_M + 10, FIELD_M / 2),
                            (FIELD_M / 2, FIELD_M / 2), (FIELD_M / 2, FIELD_M + 10),
                            (-10, FIELD_M + 10)])
    obstacles = [Obstacle(f"{seed}-{i}", shape) for i, shape in enumerate(shapes)]
    return Map.create(obstacles, boundary=boundary, name=f"robust-{seed}")


def random_queries(seed: int, count: int) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """``count`` (start, goal) pairs anywhere in and around the field: some land in obstacles or
    outside the boundary on purpose, and some on a 5 m grid, on obstacle edges and corners."""
    rng = np.random.default_rng(seed + 10_000)

    def point() -> tuple[float, float]:
        if rng.random() < 0.3:
            return (float(rng.integers(-1, 14)) * 5.0, float(rng.integers(-1, 14)) * 5.0)
        return (float(rng.uniform(-8.0, FIELD_M + 8.0)), float(rng.uniform(-8.0, FIELD_M + 8.0)))

    return [(point(), point()) for _ in range(count)]


# --- running one query, with a guard -------------------------------------------------------


class QueryHung(Exception):
    """A planner query ran longer than its guard."""


@contextlib.contextmanager
def query_guard(seconds: float, what: str) -> Iterator[None]:
    """Raise :class:`QueryHung` naming ``what`` if the block runs longer than ``seconds``.

    Uses a real-time interval timer, so only in the main thread of a POSIX process; elsewhere
    it only relies on pytest-timeout.
    """
    in_main_thread = threading.current_thread() is threading.main_thread()
    if not hasattr(signal, "setitimer") or not in_main_thread:
        yield
        return

    def on_alarm(signum: int, frame: FrameType | None) -> None:
        raise QueryHung(f"query did not finish within {seconds:g} s: {what}")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


@dataclass
class Outcome:
    """What one planner did with one query."""

    planner: str
    route_points: tuple[tuple[float, float], ...] | None  # None: NoRouteError
    length_m: float
    fallback_reason: str | None
    error: str | None
    seconds: float


def run_query(prepared: PreparedMap, start: tuple[float, float], goal: tuple[float, float],
              planner: str, what: str) -> Outcome:
    """Plan one query under the guard; a NoRouteError is an outcome, anything else raises."""
    import time

    began = time.perf_counter()
    with query_guard(QUERY_GUARD_S, f"{what} planner={planner}"):
        try:
            route = plan(prepared, start, goal, planner=planner)
        except NoRouteError as err:
            return Outcome(planner, None, math.inf, None, str(err), time.perf_counter() - began)
    trace = route.trace
    reason = trace.fallback_reason if isinstance(trace, NfsTrace) and trace.fallback else None
    if isinstance(trace, NfsTrace) and trace.fallback is not None:
        # A fallback always says why NFS gave up.
        assert trace.fallback == "exact" and trace.fallback_reason, (what, trace)
    return Outcome(planner, route.points, route.length_m, reason, None,
                   time.perf_counter() - began)


def check_query(map_: Map, prepared: PreparedMap, start: tuple[float, float],
                goal: tuple[float, float], what: str) -> dict[str, Outcome]:
    """Run every planner on one query and assert the properties in the module docstring."""
    outcomes = {p: run_query(prepared, start, goal, p, what) for p in PLANNERS}
    for outcome in outcomes.values():
        if outcome.route_points is not None:
            assert outcome.route_points[0] == start and outcome.route_points[-1] == goal, what
            assert_route_valid(map_, outcome.route_points, prepared.clearance_m)
    found = {p for p, o in outcomes.items() if o.route_points is not None}
    assert found in (set(), set(PLANNERS)), f"planners disagree on a route ({found}): {what}"
    if found:
        exact, nfs, paper = outcomes["exact"], outcomes["nfs"], outcomes["nfs-paper"]
        assert exact.length_m <= nfs.length_m + CORNER_SLACK_M, what
        assert exact.length_m <= paper.length_m + CORNER_SLACK_M, what
        assert nfs.length_m <= paper.length_m * (1 + 1e-9) + CORNER_SLACK_M, what
    return outcomes


def describe(seed: int, clearance_m: float, start: tuple[float, float],
             goal: tuple[float, float]) -> str:
    return (f"random_obstacle_map({seed}), clearance_m={clearance_m}, start={start}, "
            f"goal={goal}")


# --- the tests -----------------------------------------------------------------------------


def test_generator_makes_the_awkward_cases() -> None:
    """The maps really contain touching, overlapping and non-convex obstacles, and all three
    boundary kinds, so the properties below are tested where NFS is weakest."""
    touching = overlapping = non_convex = 0
    boundaries = set()
    for seed in range(60):
        map_ = random_obstacle_map(seed)
        boundaries.add(None if map_.boundary is None else map_.boundary.convex_hull.equals(
            map_.boundary))
        polys = [o.polygon for o in map_.obstacles]
        non_convex += sum(not o.is_convex for o in map_.obstacles)
        for i, a in enumerate(polys):
            for b in polys[i + 1:]:
                if a.touches(b):
                    touching += 1
                elif a.intersects(b):
                    overlapping += 1
    assert touching >= 20 and overlapping >= 20 and non_convex >= 5
    assert boundaries == {None, True, False}


@pytest.mark.parametrize("seed", range(240))
def test_every_route_is_valid_or_no_route(seed: int) -> None:
    map_ = random_obstacle_map(seed)
    clearance_m = CLEARANCES_M[seed % len(CLEARANCES_M)]
    try:
        prepared = prepare(map_, clearance_m)
    except NoRouteError:  # the boundary shrunk to nothing: nothing to plan
        return
    for start, goal in random_queries(seed, 3):
        check_query(map_, prepared, start, goal, describe(seed, clearance_m, start, goal))


@pytest.mark.parametrize("seed", range(40))
def test_nfs_fallbacks_say_why_and_match_exact(seed: int) -> None:
    """An ``nfs`` route from the fallback is the exact route, and the trace says why."""
    map_ = random_obstacle_map(seed)
    prepared = prepare(map_, 0.5)
    for start, goal in random_queries(seed + 7, 4):
        what = describe(seed, 0.5, start, goal)
        for planner in ("nfs", "nfs-paper"):
            outcome = run_query(prepared, start, goal, planner, what)
            if outcome.fallback_reason is None:
                continue
            exact = run_query(prepared, start, goal, "exact", what)
            assert exact.route_points is not None
            assert math.isclose(outcome.length_m, exact.length_m, rel_tol=1e-9), what
            with pytest.raises(NoRouteError, match="NFS gave up"):
                plan(prepared, start, goal, planner=planner, fallback=False)


def test_fallbacks_happen_on_these_maps() -> None:
    """The generator reaches NFS's give-up paths (else the fallback checks test nothing)."""
    reasons = []
    for seed in range(30):
        map_ = random_obstacle_map(seed)
        prepared = prepare(map_, 0.5)
        for start, goal in random_queries(seed + 7, 4):
            outcome = run_query(prepared, start, goal, "nfs-paper",
                                describe(seed, 0.5, start, goal))
            if outcome.fallback_reason:
                reasons.append(outcome.fallback_reason)
    assert reasons


def test_query_guard_stops_a_query_that_never_ends() -> None:
    """The guard itself works: a loop that never ends is stopped and named."""
    with pytest.raises(QueryHung, match="spin"), query_guard(0.05, "spin"):
        while True:
            pass


# --- regressions: extents a float cannot square ------------------------------------------


@pytest.mark.parametrize(("clearance_m", "bounded"), [(1e308, True), (1e308, False),
                                                      (1e160, False)])
def test_regression_huge_clearance_is_refused_clearly(clearance_m: float, bounded: bool) -> None:
    # Once a GEOSException or an AttributeError from inside the planner.
    map_ = Map.create([box(0, 0, 1, 1)], boundary=box(-5, -5, 5, 5) if bounded else None)
    with pytest.raises(InputError, match="clearance_m: must be a finite number of metres >= 0 "
                                         "and at most 10000000 "):
        plan(prepare(map_, clearance_m), (-2, -2), (3, 3))


@pytest.mark.parametrize("planner", ["nfs", "exact"])
def test_regression_huge_coordinates_are_refused_clearly(planner: str) -> None:
    # Once "zero-size array to reduction operation maximum" from the geometry index.
    with pytest.raises(MapError, match="must be within 10000000 m of the origin"):
        Map.create([[(0, 0), (1e155, 0), (0, 1e155)]])
    # A map built without the checks of Map.create is refused when prepared.
    raw = Map(obstacles=(Obstacle("far", box(0, 0, 1e155, 1e155)),))
    with pytest.raises(MapError, match="obstacle 'far' reaches beyond 10000000 m"):
        plan(raw, (-1, -1), (-2, -2), planner=planner)
    with pytest.raises(MapError, match="goal is beyond"):
        plan(Map.create([box(0, 0, 1, 1)]), (-3, -3), (-1e105, 1e105), planner=planner)
