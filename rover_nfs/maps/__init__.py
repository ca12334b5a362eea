"""Maps: the :class:`Map` model and its file formats.

Formats are pure ``parse_*`` / ``dump_*`` functions on text or decoded JSON; :func:`load` and
:func:`save` are the thin file wrappers that pick a format from the content and extension.
"""

from rover_nfs.maps.model import Map, Obstacle, Point, make_polygon

__all__ = ["Map", "Obstacle", "Point", "make_polygon"]
