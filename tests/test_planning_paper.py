"""The paper's single-obstacle cases (figures 1–4) and its two-obstacle example (figures 5–9).

Node numbers follow the paper: the square's corners are 1 = (0, 0), 2 = (4, 0), 3 = (4, 4),
4 = (0, 4). Route corners lie NODE_OFFSET_M outside the obstacle, hence the tolerance.
"""

from __future__ import annotations

import math

import pytest

from rover_nfs import Map, plan
from rover_nfs.planning import prepare
from rover_nfs.planning.nfs import overcome_obstacle, plan_nfs

SQUARE = [(0, 0), (4, 0), (4, 4), (0, 4)]
NODE = {1: (0.0, 0.0), 2: (4.0, 0.0), 3: (4.0, 4.0), 4: (0.0, 4.0)}


def close(p, q, tol=1e-5) -> bool:
    return math.dist(p, q) < tol


def corners_of(points) -> list[int]:
    """Paper node numbers of the route's corners (start and goal excluded)."""
    out = []
    for p in points[1:-1]:
        matches = [k for k, q in NODE.items() if close(p, q)]
        assert matches, f"route corner {p} is no node of the square"
        out.append(matches[0])
    return out


def visible_nodes(scene, point) -> set[int]:
    return {k for k, q in NODE.items() if not scene.index.blocked(point, q)}


@pytest.mark.parametrize(
    ("case", "source", "destination", "n_s", "n_d", "expected"),
    [
        # Case 1: S sees 1, 2, 4; D sees 3, 4; common node 4; S-4-D beats S-2-3-D.
        ("case 1", (-3.0, -3.0), (3.0, 7.0), 3, 2, [4]),
        # Case 2: S sees 1, 2; D sees 3, 4; no common node; S-2-3-D beats S-1-4-D.
        ("case 2", (3.0, -3.0), (3.5, 7.0), 2, 2, [2, 3]),
        # Case 3: S sees 1, 4; D sees 3, 4; one common node: S-4-D.
        ("case 3", (-3.0, 2.0), (3.5, 5.0), 2, 2, [4]),
        # Case 4: S sees 1, 2, 4; D sees 2, 3, 4; two common nodes (the paper's figure labels
        # them 2 and 3; in cyclic order they are 2 and 4); S-2-D beats S-4-D.
        ("case 4", (-3.0, -1.0), (7.0, 4.5), 3, 3, [2]),
    ],
)
def test_single_obstacle_cases(case, source, destination, n_s, n_d, expected) -> None:
    square = Map.create([SQUARE])
    scene = prepare(square, 0.0).nfs_scene
    assert scene.index.blocked(source, destination), f"{case}: S must not see D"
    # The nodes each end sees, as the paper counts them (tested against the bare square).
    assert len(visible_nodes(scene, source)) == n_s
    assert len(visible_nodes(scene, destination)) == n_d
    chain = overcome_obstacle(scene, 0, source, destination)
    assert corners_of([source, *chain, destination]) == expected
    for planner in ("nfs-paper", "nfs", "exact"):
        route = plan(square, source, destination, planner=planner, clearance_m=0.0)
        assert corners_of(route.points) == expected, planner


def test_case_2_other_side_is_longer() -> None:
    """Case 2 compares both detours; the rejected one (S-1-4-D) is really longer."""
    s, d = (3.0, -3.0), (3.5, 7.0)
    chosen = math.dist(s, NODE[2]) + 4.0 + math.dist(NODE[3], d)
    rejected = math.dist(s, NODE[1]) + 4.0 + math.dist(NODE[4], d)
    assert chosen < rejected


# Figures 5–9: obstacle 1 (nodes 5, 6 on its south side) is nearer S; obstacle 2, inclined,
# (node 2 its southern corner) is nearer D. Both are in the way of S→D.
OBSTACLE_1 = [(3, -3), (7, -3), (7, 3), (3, 3)]
OBSTACLE_2 = [(11.5, 0.5), (14, -2), (16.5, 0.5), (14, 3)]
S, D = (0.0, 0.0), (20.0, 0.0)
FIG_NODE = {5: (3.0, -3.0), 6: (7.0, -3.0), 2: (14.0, -2.0)}


def fig_numbers(points) -> list[int]:
    out = []
    for p in points:
        matches = [k for k, q in FIG_NODE.items() if close(p, q)]
        assert matches, f"{p} is none of the paper's nodes 5, 6, 2"
        out.append(matches[0])
    return out


def test_two_obstacle_example_route_s_5_6_2_d() -> None:
    scene_map = Map.create([OBSTACLE_1, OBSTACLE_2], start=S, goal=D)
    scene = prepare(scene_map, 0.0).nfs_scene
    result = plan_nfs(scene, S, D)
    assert fig_numbers(result.points[1:-1]) == [5, 6, 2]
    # Figure 6-7: from S, overcoming obstacle 2 gives node 2, then obstacle 1 gives 6, then 5.
    first = result.trace.steps[0]
    assert fig_numbers(first.temporary_destinations) == [2, 6, 5]
    assert fig_numbers([first.next_source]) == [5]
    # Figure 8: from node 5 the temporary destination path is 5-6-2-D.
    second = result.trace.steps[1]
    assert fig_numbers(second.temporary_destinations) == [2, 6]
    assert fig_numbers(result.trace.temporary_sources) == [5, 6, 2]
    # And it is the shortest route: the exact planner agrees.
    exact = plan(scene_map, planner="exact", clearance_m=0.0)
    assert math.isclose(exact.length_m, math.fsum(
        math.dist(a, b) for a, b in zip(result.points, result.points[1:], strict=False)
    ), rel_tol=1e-9)
    assert plan(scene_map, planner="nfs-paper", clearance_m=0.0).points == result.points
