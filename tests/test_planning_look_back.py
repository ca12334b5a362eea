"""NFS's bounded look-back (``plan_nfs(look_back=k)``) and its one-pass hull chains.

The look-back makes each back-chain start at most k temporary destinations back toward the
goal: on short routes that is the paper's search itself, on long ones it costs far fewer core
steps and still gives a valid route. The one-pass hull chains must be the chains that inserting
source and target into the corner ring gives, wherever they answer.
"""

from __future__ import annotations

import math
import random

import pytest
from planning_checks import assert_route_valid

from rover_nfs import prepare
from rover_nfs.geometry.polygons import extend_convex_ring
from rover_nfs.planning import nfs as nfs_module
from rover_nfs.planning.nfs import plan_nfs
from rover_nfs.planning.refine import LOOK_BACK_DESTINATIONS
from rover_nfs.testing import orchard, random_endpoints, random_field


def core_steps(result: nfs_module.NfsResult) -> int:
    return sum(len(step.temporary_destinations) for step in result.trace.steps)


@pytest.mark.parametrize("seed", range(4))
def test_where_no_back_chain_is_longer_than_the_look_back_the_route_is_the_papers(
        seed: int) -> None:
    map_ = random_field(100, seed=seed)
    scene = prepare(map_, 1.0).nfs_scene
    for start, goal in random_endpoints(map_, 3, seed=seed, clearance_m=1.0):
        paper = plan_nfs(scene, start, goal)
        longest = max(len(step.temporary_destinations) for step in paper.trace.steps)
        bounded = plan_nfs(scene, start, goal, look_back=max(longest - 1, 1))
        assert bounded.points == paper.points
        assert bounded.trace.steps == paper.trace.steps


def test_across_an_orchard_the_look_back_costs_fewer_core_steps_and_the_route_is_valid(
        ) -> None:
    map_ = orchard(30, 30, seed=0)
    assert map_.start is not None and map_.goal is not None
    scene = prepare(map_, 1.0).nfs_scene
    paper = plan_nfs(scene, map_.start, map_.goal)
    longest = max(len(step.temporary_destinations) for step in paper.trace.steps)
    assert longest > LOOK_BACK_DESTINATIONS + 1  # the look-back does cut chains short here
    for look_back in (2, LOOK_BACK_DESTINATIONS):
        bounded = plan_nfs(scene, map_.start, map_.goal, look_back=look_back)
        assert core_steps(bounded) < core_steps(paper)
        assert bounded.points[0] == map_.start and bounded.points[-1] == map_.goal
        assert_route_valid(map_, bounded.points, 1.0)
        # Each advance goes to a destination the source sees.
        for a, b in zip(bounded.points, bounded.points[1:], strict=False):
            assert scene.visible(a, b)


@pytest.mark.parametrize("look_back", [0, -3])
def test_a_look_back_below_one_is_refused(look_back: int) -> None:
    scene = prepare(random_field(10, seed=1), 1.0).nfs_scene
    with pytest.raises(ValueError, match="look_back must be at least 1"):
        plan_nfs(scene, (0.0, 0.0), (1.0, 1.0), look_back=look_back)


def chains_by_insertion(ring: list[tuple[float, float]], source: tuple[float, float],
                        target: tuple[float, float]) -> list[list[tuple[float, float]]] | None:
    with_source = extend_convex_ring(ring, source)
    hull = extend_convex_ring(with_source, target) if with_source is not None else None
    if hull is None or source not in hull:
        return None
    start = hull.index(source)
    rotated = hull[start:] + hull[:start]
    t_pos = rotated.index(target)
    return [rotated[1:t_pos], list(reversed(rotated[t_pos + 1:]))]


def test_one_pass_hull_chains_are_the_chains_of_inserting_source_then_target() -> None:
    rng = random.Random(5)
    answered = 0
    for _ in range(4000):
        k = rng.randint(3, 16)
        radius_m = rng.uniform(0.5, 3.0)
        angles = sorted(rng.uniform(0.0, 2 * math.pi) for _ in range(k))
        ring = [(radius_m * math.cos(a), radius_m * math.sin(a)) for a in angles]
        # Source and target on opposite sides, as when the leg between them crosses the ring.
        a = rng.uniform(0.0, 2 * math.pi)
        b = a + math.pi + rng.uniform(-1.0, 1.0)
        source = (rng.uniform(1.0, 8.0) * math.cos(a), rng.uniform(1.0, 8.0) * math.sin(a))
        target = (rng.uniform(1.0, 8.0) * math.cos(b), rng.uniform(1.0, 8.0) * math.sin(b))
        fast = nfs_module._hull_chains(ring, source, target)
        if fast is None:
            continue
        answered += 1
        assert fast == chains_by_insertion(ring, source, target)
    assert answered > 1000  # the one pass answers the usual case
