"""Geometry for planning: inflation by clearance, convex hulls, blocked-segment tests.

Everything is in local metres and pure: no I/O, no clock. Planners see obstacles through
:class:`~rover_nfs.geometry.index.SegmentIndex`, which answers "which obstacles does the
segment P→Q pass through, in order" without looking at every obstacle.
"""

from rover_nfs.geometry.index import SegmentIndex
from rover_nfs.geometry.polygons import (
    NODE_OFFSET_M,
    convex_hull_indices,
    inflate,
    inflate_all,
    ring_next,
    ring_previous,
    ring_vertices,
)

__all__ = [
    "NODE_OFFSET_M",
    "SegmentIndex",
    "convex_hull_indices",
    "inflate",
    "inflate_all",
    "ring_next",
    "ring_previous",
    "ring_vertices",
]
