"""Maps: the :class:`Map` model and its file formats.

Formats are pure ``parse_*`` / ``dump_*`` functions on decoded JSON (shapefiles: on the
files' bytes); :func:`load_map` and :func:`save_map` are the thin file wrappers that pick a
format from the content and extension.
"""

from rover_nfs.maps.geojson import dump_geojson, parse_geojson
from rover_nfs.maps.io import FORMATS, MAX_MAP_FILE_BYTES, detect_format, load_map, save_map
from rover_nfs.maps.local_json import dump_local_json, parse_local_json
from rover_nfs.maps.model import Map, Obstacle, Point, make_polygon
from rover_nfs.maps.qgc_plan import dump_qgc_plan_geofence, parse_qgc_plan
from rover_nfs.maps.shapefile import parse_shapefile

__all__ = [
    "FORMATS",
    "MAX_MAP_FILE_BYTES",
    "Map",
    "Obstacle",
    "Point",
    "detect_format",
    "dump_geojson",
    "dump_local_json",
    "dump_qgc_plan_geofence",
    "load_map",
    "make_polygon",
    "parse_geojson",
    "parse_local_json",
    "parse_qgc_plan",
    "parse_shapefile",
    "save_map",
]
