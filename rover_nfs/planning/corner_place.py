"""Waypoints placed for the corners ArduPilot Rover drives: a route planned at the clearance
asked, each turning waypoint pushed out just as far as the track through it needs, runs of
small corners merged into the few turning points they need, and the whole predicted track
checked against every obstacle's true shape.

Rover does not drive through a waypoint: it blends each corner
(:func:`~rover_nfs.planning.corner_model.corner_blend`), passing inside it by the cut. Planning
every leg at ``clearance + WP_RADIUS`` keeps the clearance at the corners but costs length on
every leg; here the legs are planned at ``clearance + TRACK_MARGIN_M`` and only the corners
are moved:

- **Placement** (:func:`place_corners`): the route is driven through the model
  (:func:`~rover_nfs.planning.corner_model.predict_route`, every 20 ms loop step); wherever the
  track comes closer than ``clearance + TRACK_MARGIN_M`` to an obstacle's true shape (a circle
  as a circle) or to the boundary, the corner it is blending is pushed outward along its
  bisector (away from the inside of the turn, where the obstacle the corner wraps lies) by
  what is missing, and the route is driven again, until the whole track keeps it. A corner
  that cannot be fixed so (the shortfall is on a straight leg, the push does not help, the
  waypoint is a goal that must stay) gives up: the caller plans that route wider.
- **Merging** (:func:`merge_corners`): consecutive corners turning the same way are replaced
  by the point where the leg before them and the leg after them meet, when that point is
  within the slack (``MAX(WP_RADIUS, TURN_RADIUS)``, what the old planning added everywhere)
  of the corners it replaces and its two legs keep the planning clearance: a circle drawn as
  a 64-gon becomes a few corners, each blended at speed instead of crawling along its short
  legs. A merged route is placed and checked as any other.
- **Choice** (:func:`choose`): among the routes that keep the clearance, ``prefer="length"``
  takes the shortest, ``prefer="time"`` the quickest to drive (by the model) among those at
  most :data:`LENGTH_EXCESS` longer than the shortest.

What the model does not cover, and how it is allowed for:

- the vehicle's own error against the model (SITL: cuts within 0.2 m of the model up to 90°;
  at 135° it cuts less than the model, which is on the safe side): the track is held
  :data:`TRACK_MARGIN_M` (0.2 m) beyond the clearance asked, and the legs are planned so;
- the swing outside the next leg after a sharp turn (SITL: up to 0.95 m after 135° at 5 m/s):
  after every turn sharper than 90° the next leg, for the distance the vehicle takes to settle
  (:data:`SETTLE_S` at ``WP_SPEED``), is checked offset outward by :func:`swing_m` (1 m per
  45° beyond 90°), against the clearance asked;
- a loop step of travel: the track is measured as the polyline through its 20 ms samples;
  through a corner its chords lie on the inside of the curve, toward the obstacle the corner
  wraps, so the distance measured is never more than the curve's, and at 5 m/s a chord is
  0.1 m long, its sagitta on the tightest blend under a millimetre.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import LineString, Polygon

from rover_nfs.maps.model import Map
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.corner_model import DrivingParams, RoutePrediction, predict_route

__all__ = [
    "LENGTH_EXCESS",
    "PREFER_CHOICES",
    "SETTLE_S",
    "TRACK_MARGIN_M",
    "Placed",
    "TrueShapes",
    "choose",
    "merge_corners",
    "place_corners",
    "swing_m",
]

#: Beyond the clearance asked, what the predicted track (and so each planned leg) keeps: the
#: model's error against ArduPilot SITL at corners up to 90° (benchmarks/corner_model.py).
TRACK_MARGIN_M = 0.2
#: After a sharp turn the vehicle settles onto the next leg within this many seconds at
#: ``WP_SPEED`` (SITL: the swing after 135° was over within about 2 s at 5 m/s).
SETTLE_S = 3.0
#: ``prefer="time"`` takes a quicker route at most this much longer than the shortest that
#: keeps the clearance (2%: on a 500 m route 10 m, 5 s at 2 m/s, less than the crawl along a
#: drawn circle's short legs that merging saves).
LENGTH_EXCESS = 0.02
#: ``--prefer``'s choices (default ``time``: arriving sooner is what a field run is waiting
#: for, and the length is bounded by :data:`LENGTH_EXCESS`).
PREFER_CHOICES = ("time", "length")
#: Pushes per route before placement gives up.
MAX_ROUNDS = 12
#: A circle measured as this circumscribed polygon: at most 0.01% of its radius off (2 mm at
#: 20 m), always on the near side, so the clearance measured is never more than the true one.
CIRCLE_SIDES = 256


def swing_m(turn_deg: float) -> float:
    """How far the vehicle may swing outside the next leg after a turn of ``turn_deg``: none
    up to 90°, then 1 m per 45° (SITL: 0.95 m after 135°)."""
    return max(0.0, abs(turn_deg) - 90.0) / 45.0


class TrueShapes:
    """A map's obstacles as they are (a circle as a circle, to :data:`CIRCLE_SIDES`) and its
    boundary, for measuring how close a track comes to them; and ``keep_out`` zones (a fence's
    exclusion polygons, already grown by the clearance) whose distance counts ``keep_out_m``
    more, so that a track clear of the obstacles by the clearance is clear of them too."""

    def __init__(self, map_: Map, *, keep_out: Sequence[Polygon] = (),
                 keep_out_m: float = 0.0) -> None:
        shapes: list[Polygon] = []
        for obstacle in map_.obstacles:
            if obstacle.circle is not None:
                shapes.append(obstacle.circle.polygon(circumscribe=True, sides=CIRCLE_SIDES))
            else:
                shapes.append(obstacle.polygon)
        self.shapes = shapes
        self.tree = shapely.STRtree(shapes) if shapes else None
        self.boundary: Polygon | None = map_.boundary
        self.keep_out_tree = shapely.STRtree(list(keep_out)) if keep_out else None
        self.keep_out_m = keep_out_m

    def clearance_m(self, xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """For each point of ``xy`` (n × 2), its distance to the nearest obstacle or the
        boundary (negative: inside an obstacle, or outside the boundary)."""
        points = shapely.points(xy)
        out = np.full(len(xy), np.inf)
        for tree, extra in ((self.tree, 0.0), (self.keep_out_tree, self.keep_out_m)):
            if tree is not None:
                index, dist = tree.query_nearest(points, return_distance=True,
                                                 all_matches=False)
                near = np.full(len(xy), np.inf)
                near[index[0]] = np.where(dist == 0.0, -1.0, dist + extra)
                out = np.minimum(out, near)
        if self.boundary is not None:
            edge = shapely.distance(points, self.boundary.exterior)
            within = shapely.contains_xy(self.boundary, xy[:, 0], xy[:, 1])
            out = np.minimum(out, np.where(within, edge, -edge))
        return out

    def line_clearance_m(self, points: Sequence[XY]) -> float:
        """The closest the polyline through ``points`` comes to an obstacle or the boundary
        (negative: through an obstacle or out of the boundary)."""
        line = LineString(points)
        best = math.inf
        for tree, extra in ((self.tree, 0.0), (self.keep_out_tree, self.keep_out_m)):
            if tree is not None:
                near = tree.query_nearest(line, return_distance=True, all_matches=False)
                if near[1].size:
                    gap = float(near[1][0])
                    best = min(best, -1.0 if gap == 0.0 else gap + extra)
        if self.boundary is not None:
            if not self.boundary.contains(line):
                return -1.0
            best = min(best, float(line.distance(self.boundary.exterior)))
        return best


@dataclass(frozen=True)
class Placed:
    """A route whose predicted track keeps the clearance."""

    points: tuple[XY, ...]
    prediction: RoutePrediction
    closest_m: float  # the predicted track's closest approach to an obstacle or the boundary
    pushed: int  # corners moved out
    merged: int = 0  # corners removed by merging
    how: str = "placed"
    #: The index in ``points`` of each point that had to stay (goals), in order.
    goal_at: tuple[int, ...] = ()

    @property
    def length_m(self) -> float:
        return math.fsum(map(math.dist, self.points, self.points[1:]))

    @property
    def time_s(self) -> float:
        return self.prediction.time_s


def _outward(a: XY, b: XY, c: XY) -> tuple[float, float] | None:
    """The unit vector at corner b away from the inside of the turn (None: no turn)."""
    la, lc = math.dist(a, b), math.dist(b, c)
    if la == 0.0 or lc == 0.0:
        return None
    u1 = ((b[0] - a[0]) / la, (b[1] - a[1]) / la)
    u2 = ((c[0] - b[0]) / lc, (c[1] - b[1]) / lc)
    dx, dy = u1[0] - u2[0], u1[1] - u2[1]
    norm = math.hypot(dx, dy)
    return None if norm < 1e-9 else (dx / norm, dy / norm)


def _swing_shortfall(points: Sequence[XY], prediction: RoutePrediction, shapes: TrueShapes,
                     clearance_m: float, params: DrivingParams) -> bool:
    """Whether the swing outside the next leg after a sharp turn comes too close."""
    for corner in prediction.corners:
        swing = swing_m(corner.turn_deg)
        if swing <= 0.0 or corner.stops:
            continue
        k = corner.index
        b, c = points[k], points[k + 1]
        length = math.dist(b, c)
        ux, uy = (c[0] - b[0]) / length, (c[1] - b[1]) / length
        # Outside the next leg: to its right after a left turn, to its left after a right one.
        side = -1.0 if corner.turn_deg > 0 else 1.0
        nx, ny = -uy * side * swing, ux * side * swing
        reach = min(length, SETTLE_S * params.speed_m_s)
        offset = [(b[0] + nx, b[1] + ny), (b[0] + ux * reach + nx, b[1] + uy * reach + ny)]
        if shapes.line_clearance_m(offset) < clearance_m:
            return True
    return False


def place_corners(points: Sequence[XY], shapes: TrueShapes, params: DrivingParams,
                  clearance_m: float, *, fixed: Sequence[int] = (),
                  holds_s: Mapping[int, float] | None = None) -> Placed | None:
    """``points`` with each corner whose predicted track comes closer than ``clearance_m +
    TRACK_MARGIN_M`` pushed out along its bisector until the whole track keeps it (see the
    module), or ``None`` when that cannot be done. ``fixed``: indices that must not move (the
    start and the last point never do; goals); ``holds_s``: holds by index, as
    :func:`~rover_nfs.planning.corner_model.predict_route` takes them."""
    need = clearance_m + TRACK_MARGIN_M
    pts = [(float(x), float(y)) for x, y in points]
    keep = {0, len(pts) - 1, *fixed}
    pushed: set[int] = set()
    last_short: dict[int, float] = {}
    for _ in range(MAX_ROUNDS):
        prediction = predict_route(pts, params, holds_s=holds_s)
        xy = np.array([(s.x_m, s.y_m) for s in prediction.track])
        gaps = shapes.clearance_m(xy)
        # Between samples too: the track is the polyline through them.
        closest = min(float(gaps.min()), shapes.line_clearance_m(prediction.track_xy()))
        if closest >= need - 1e-9:
            if _swing_shortfall(pts, prediction, shapes, clearance_m, params):
                return None
            # The legs as straight lines keep the clearance too: a rover that stops at a
            # waypoint (a skid-steering one pivots at sharp corners; the vehicle's steering
            # is not known here) drives them so.
            if pushed and shapes.line_clearance_m(pts) < clearance_m - 1e-9:
                return None
            return Placed(tuple(pts), prediction, closest, len(pushed),
                          goal_at=tuple(sorted(keep - {0})))
        corners = prediction.corners
        if not corners:
            return None
        times = np.array([c.time_s for c in corners])
        sample_t = np.array([s.time_s for s in prediction.track])
        short = np.nonzero(gaps < need - 1e-9)[0]
        if short.size == 0:
            # Short only between samples: push the corner nearest the closest sample.
            short = np.array([int(np.argmin(gaps))])
        nearest = np.abs(sample_t[short][:, None] - times[None, :]).argmin(axis=1)
        shortfall: dict[int, float] = {}
        reach = 2.0 * params.corner_radius_m + 3.0 * params.speed_m_s
        for sample, k in zip(short.tolist(), nearest.tolist(), strict=True):
            corner = corners[k]
            if math.dist(xy[sample], pts[corner.index]) > reach:
                return None  # short on a straight leg: no corner to push
            missing = need - float(gaps[sample])
            shortfall[corner.index] = max(shortfall.get(corner.index, 0.0), missing)
        for index, missing in shortfall.items():
            if index in keep:
                return None
            if missing >= last_short.get(index, math.inf) - 1e-3:
                return None  # the push did not help (a narrow gap: the other side is near)
            last_short[index] = missing
            out = _outward(pts[index - 1], pts[index], pts[index + 1])
            if out is None:
                return None
            step = missing + 0.02
            pts[index] = (pts[index][0] + out[0] * step, pts[index][1] + out[1] * step)
            pushed.add(index)
    return None


def _line_intersection(p: XY, u: XY, q: XY, w: XY) -> tuple[float, float] | None:
    """Where p + s·u meets q + t·w: (s, t), None when parallel."""
    det = u[0] * (-w[1]) - u[1] * (-w[0])
    if abs(det) < 1e-12:
        return None
    rx, ry = q[0] - p[0], q[1] - p[1]
    s = (rx * (-w[1]) - ry * (-w[0])) / det
    t = (u[0] * ry - u[1] * rx) / det
    return s, t


def _unit(a: XY, b: XY) -> XY:
    d = math.dist(a, b)
    return ((b[0] - a[0]) / d, (b[1] - a[1]) / d)


def _turn_sign(a: XY, b: XY, c: XY) -> float:
    return (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])


def merge_corners(points: Sequence[XY], shapes: TrueShapes, need_m: float, slack_m: float,
                  *, fixed: Sequence[int] = ()) -> tuple[tuple[XY, ...], int, dict[int, int]]:
    """``points`` with runs of consecutive corners that turn the same way replaced, each by
    the point where the leg before the run and the leg after it meet, when that point is
    within ``slack_m`` of every corner it replaces and its two legs keep ``need_m`` from the
    shapes (greedy, longest run first from each corner). Returns the points, how many corners
    went, and where each kept index of ``points`` is in the result (for goals)."""
    pts = list(points)
    keep = {0, len(pts) - 1, *fixed}
    out: list[XY] = [pts[0]]
    where: dict[int, int] = {0: 0}
    i = 1
    removed = 0
    while i < len(pts) - 1:
        best: tuple[int, XY] | None = None
        if i not in keep:
            sign = _turn_sign(pts[i - 1], pts[i], pts[i + 1])
            j = i + 1
            while j < len(pts) - 1 and j not in keep and sign * _turn_sign(
                    pts[j - 1], pts[j], pts[j + 1]) > 0:
                merged = _merged_point(out[-1], pts, i, j, shapes, need_m, slack_m)
                if merged is None:
                    break
                best = (j, merged)
                j += 1
        if best is None:
            where[i] = len(out)
            out.append(pts[i])
            i += 1
            continue
        j, merged = best
        out.append(merged)
        removed += j - i
        i = j + 1
    where[len(pts) - 1] = len(out)
    out.append(pts[-1])
    return tuple(out), removed, where


def _merged_point(before: XY, pts: Sequence[XY], i: int, j: int, shapes: TrueShapes,
                  need_m: float, slack_m: float) -> XY | None:
    """The one corner that replaces corners i..j (see :func:`merge_corners`), or None."""
    u = _unit(before, pts[i])
    w = _unit(pts[j], pts[j + 1])
    hit = _line_intersection(pts[i], u, pts[j], w)
    if hit is None:
        return None
    s, t = hit
    if s < 0.0 or t > 0.0:
        return None  # the lines meet behind the run: not a convex run to cut across
    p = (pts[i][0] + s * u[0], pts[i][1] + s * u[1])
    if any(math.dist(p, pts[k]) > slack_m for k in range(i, j + 1)):
        return None
    if shapes.line_clearance_m([before, p, pts[j + 1]]) < need_m:
        return None
    return p


def choose(candidates: Sequence[Placed], prefer: str) -> Placed:
    """The route to drive: the shortest (``"length"``), or the quickest by the model among
    those at most :data:`LENGTH_EXCESS` longer than the shortest (``"time"``)."""
    if prefer not in PREFER_CHOICES:
        raise ValueError(f"prefer: one of {', '.join(PREFER_CHOICES)}, got {prefer!r}")
    shortest = min(candidates, key=lambda c: c.length_m)
    if prefer == "length":
        return shortest
    near = [c for c in candidates if c.length_m <= shortest.length_m * (1.0 + LENGTH_EXCESS)]
    return min(near, key=lambda c: (c.time_s, c.length_m))
