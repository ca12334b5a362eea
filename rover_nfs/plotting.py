"""Pictures of maps and routes (PNG, SVG or PDF by the file's extension), with matplotlib.

The picture shows the boundary, each obstacle as given (filled) and as inflated by the
clearance (dashed), the route, NFS's temporary destinations and sources (of a one-goal
route), each goal of a route through several (numbered), and optionally a driven track beside
the planned route. matplotlib runs on its file-only backend, so no display
is needed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from shapely.geometry import Polygon

from rover_nfs.maps.model import Map
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.route import NfsTrace, Route
from rover_nfs.planning.scene import PreparedMap

__all__ = ["plot_route"]


def _outline(ax, polygon: Polygon, **style) -> None:  # type: ignore[no-untyped-def]
    xs, ys = polygon.exterior.xy
    ax.plot(xs, ys, **style)


def _goals(ax, route: Route, labels: Sequence[str] | None) -> None:  # type: ignore[no-untyped-def]
    """Each goal of a route through several, a star with its label beside it."""
    at = route.goal_indices
    if route.points[at[-1]] == route.start:
        at = at[:-1]  # the way back ends at the start, marked as such already
    names = list(labels) if labels is not None else [str(n) for n in range(1, len(at) + 1)]
    points = [route.points[i] for i in at]
    ax.plot([p[0] for p in points], [p[1] for p in points], "*", color="tab:purple",
            markersize=12, linestyle="none", label="goals")
    for (x, y), name in zip(points, names, strict=False):
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8,
                    color="tab:purple")


def plot_route(
    map_: Map,
    route: Route | None,
    path: str | Path,
    *,
    prepared: PreparedMap | None = None,
    driven_track: Sequence[XY] | None = None,
    title: str | None = None,
    goal_labels: Sequence[str] | None = None,
) -> Path:
    """Draw ``map_`` with ``route`` (and ``driven_track``) into the picture file ``path``.

    A route through several goals (``route.goal_indices``) has each goal marked and labelled
    with ``goal_labels`` (one per goal in visiting order; default 1, 2, 3, ...).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, ax = plt.subplots(figsize=(10, 8), dpi=110)
    try:
        if map_.boundary is not None:
            _outline(ax, map_.boundary, color="black", linewidth=1.5, label="boundary")
        clearance_m = route.clearance_m if route is not None else 0.0
        if prepared is None and clearance_m > 0.0:
            from rover_nfs.planning.scene import prepare

            prepared = prepare(map_, clearance_m)
        # One collection each for the obstacles and their inflated outlines: an artist per
        # obstacle cost most of the drawing on a field of many.
        from matplotlib.collections import LineCollection, PolyCollection

        if map_.obstacles:
            ax.add_collection(PolyCollection(
                [list(o.polygon.exterior.coords) for o in map_.obstacles], facecolors="0.55",
                edgecolors="0.55", alpha=0.8, label="obstacle"))
        if prepared is not None and prepared.clearance_m > 0.0 and prepared.exact_scene.obstacles:
            ax.add_collection(LineCollection(
                [list(o.blocking.exterior.coords) for o in prepared.exact_scene.obstacles],
                colors="tab:red", linestyles="--", linewidths=0.8,
                label=f"inflated by {prepared.clearance_m:g} m"))
            ax.autoscale_view()
        if route is not None:
            xs = [p[0] for p in route.points]
            ys = [p[1] for p in route.points]
            ax.plot(xs, ys, "-o", color="tab:green", linewidth=2, markersize=4,
                    label=f"route ({route.planner}, {route.length_m:.1f} m)")
            trace = route.trace
            if isinstance(trace, NfsTrace) and trace.fallback is None:
                dests = trace.temporary_destinations
                if dests:
                    ax.plot([p[0] for p in dests], [p[1] for p in dests], "x", color="tab:orange",
                            markersize=7, label="temporary destinations")
                srcs = trace.temporary_sources
                if srcs:
                    ax.plot([p[0] for p in srcs], [p[1] for p in srcs], "o", mfc="none",
                            color="tab:blue", markersize=9, label="temporary sources")
            ax.plot(*route.start, "s", color="tab:blue", markersize=8, label="start")
            if route.goal_indices:
                _goals(ax, route, goal_labels)
            else:
                ax.plot(*route.goal, "*", color="tab:purple", markersize=12, label="goal")
        if driven_track:
            # On top and thin, so the corners it cuts show against the planned route.
            ax.plot([p[0] for p in driven_track], [p[1] for p in driven_track], "-",
                    color="black", linewidth=0.9, zorder=5, label="driven")
        ax.set_aspect("equal")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.grid(True, linewidth=0.3)
        ax.set_title(title or (map_.name or "rover-nfs route"))
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
        path.parent.mkdir(parents=True, exist_ok=True)
        # A fixed layout with room on the right for the legend: "tight" bounds would draw the
        # whole figure twice (once to measure it), which doubled the time of a picture.
        fig.subplots_adjust(left=0.07, right=0.77, bottom=0.07, top=0.95)
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path
