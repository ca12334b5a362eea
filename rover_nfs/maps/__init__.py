"""Maps: the :class:`Map` model and its file formats.

Formats are pure ``parse_*`` / ``dump_*`` functions on decoded JSON (on text for polyfence
files, on the file's bytes for KML and shapefiles); fences of every source become maps by one
rule (:func:`fence_to_map`); :func:`load_map` and :func:`save_map` are the thin file wrappers
that pick a format from the content and extension.
:mod:`rover_nfs.maps.inflated` is how a file says its obstacles already hold a clearance.
"""

from rover_nfs.maps.fence_map import fence_to_map
from rover_nfs.maps.geojson import dump_geojson, parse_geojson
from rover_nfs.maps.io import FORMATS, MAX_MAP_FILE_BYTES, detect_format, load_map, save_map
from rover_nfs.maps.kml import dump_kml, parse_kml
from rover_nfs.maps.local_json import dump_local_json, parse_local_json
from rover_nfs.maps.model import Map, Obstacle, Point, make_polygon
from rover_nfs.maps.polyfence import dump_polyfence, parse_polyfence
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
    "dump_kml",
    "dump_local_json",
    "dump_polyfence",
    "dump_qgc_plan_geofence",
    "fence_to_map",
    "load_map",
    "make_polygon",
    "parse_geojson",
    "parse_kml",
    "parse_local_json",
    "parse_polyfence",
    "parse_qgc_plan",
    "parse_shapefile",
    "save_map",
]
