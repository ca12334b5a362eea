"""The floor of a one-shot plan: what any planner must at least do with a map file.

Reads a local JSON map, builds every obstacle with shapely, inflates them by the clearance
and merges the touching ones (index pairs, then a union per group), and prints how many
groups and merged groups it found. It imports only what that needs (json, numpy, shapely):
``benchmarks/field_scale.py`` runs it as a new process beside each one-shot ``rover-nfs plan``
and divides by its wall time.

    python benchmarks/floor.py MAP.json [CLEARANCE_M]
"""

import json
import sys

import numpy as np
import shapely


def floor(path: str, clearance_m: float) -> tuple[int, int]:
    """Read, build, inflate and merge; the number of groups and of merged ones."""
    with open(path, encoding="utf-8") as file:
        data = json.load(file)
    rings = [o["polygon"] for o in data["obstacles"]]
    counts = np.fromiter(map(len, rings), dtype=np.int64, count=len(rings))
    coords = np.array([p for ring in rings for p in ring], dtype=np.float64)
    polygons = shapely.polygons(shapely.linearrings(
        coords, indices=np.repeat(np.arange(len(rings)), counts)))
    grown = shapely.buffer(polygons, clearance_m, join_style="mitre", mitre_limit=2.0)
    left, right = shapely.STRtree(grown).query(grown, predicate="dwithin", distance=4e-6)
    parent = list(range(len(grown)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in zip(left.tolist(), right.tolist(), strict=True):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
    groups: dict[int, list[int]] = {}
    for i in range(len(grown)):
        groups.setdefault(find(i), []).append(i)
    merged = [shapely.union_all(grown[g]) for g in groups.values() if len(g) > 1]
    return len(groups), len(merged)


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        raise SystemExit(__doc__.strip().splitlines()[-1].strip())
    print(*floor(sys.argv[1], float(sys.argv[2]) if len(sys.argv) == 3 else 1.0))
