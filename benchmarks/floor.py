"""The floor of a one-shot plan: what any planner must at least do with a map file.

Reads a map file, builds every obstacle with shapely, inflates them by the clearance and
merges the touching ones (index pairs, then a union per group), and prints how many groups
and merged groups it found. It imports only what that needs (json, numpy, shapely):
``benchmarks/field_scale.py`` runs it as a new process beside each one-shot ``rover-nfs plan``
and divides by its wall time.

The file's extension says how its obstacles are read: ``.json`` a local JSON map's
``polygon`` lists (metres); ``.geojson`` the outer rings of its Polygon features, ``.plan``
the polygons of its ``geoFence``, ``.kml`` the outer boundaries of its Polygons but the one
named ``boundary`` (XML, read with lxml), ``.zip`` a zipped shapefile's polygon records but
the one named ``field`` (read with pyshp) — degrees, put into metres around the first
position, on the sphere: any reader must do at least that much with them.

    python benchmarks/floor.py MAP.json|MAP.geojson|MAP.plan|MAP.kml|MAP.zip [CLEARANCE_M]
"""

import json
import sys

import numpy as np
import shapely

EARTH_RADIUS_M = 6_371_008.8


def metres(lon_lat: np.ndarray) -> np.ndarray:
    """Longitude/latitude (n, 2) in metres east/north of the first position, on the sphere."""
    lon0, lat0 = lon_lat[0]
    scale = np.pi / 180.0 * EARTH_RADIUS_M
    return np.column_stack([(lon_lat[:, 0] - lon0) * scale * np.cos(np.radians(lat0)),
                            (lon_lat[:, 1] - lat0) * scale])


def kml_rings(path: str) -> list[list[list[float]]]:
    """The outer boundary of every Polygon of a KML file but the boundary's, ``[lon, lat]``."""
    from lxml import etree

    root = etree.parse(path, etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
    texts = [placemark.find(".//{*}outerBoundaryIs//{*}coordinates").text
             for placemark in root.iter("{*}Placemark")
             if placemark.findtext("{*}name") != "boundary"
             and placemark.find(".//{*}Polygon") is not None]
    rings = []
    for text in texts:
        values = list(map(float, text.replace(",", " ").split()))
        width = len(values) // len(text.split())
        rings.append([values[k:k + 2] for k in range(0, len(values), width)])
    return rings


def shapefile_rings(path: str) -> list[list[list[float]]]:
    """The first part of every polygon record of a zipped shapefile's polygon layers but the
    one named ``field``, ``[lon, lat]``."""
    import io
    import zipfile

    import shapefile as pyshp

    rings = []
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
        for shp in (n for n in names if n.lower().endswith(".shp")):
            stem = shp[:-4]
            reader = pyshp.Reader(shp=io.BytesIO(archive.read(shp)),
                                  shx=io.BytesIO(archive.read(stem + ".shx")),
                                  dbf=io.BytesIO(archive.read(stem + ".dbf")))
            if reader.shapeType != pyshp.POLYGON:
                continue
            for record in reader.iterShapeRecords():
                if record.record[0] != "field":
                    points = record.shape.points
                    rings.append([list(p) for p in points[:record.shape.parts[1]
                                                          if len(record.shape.parts) > 1
                                                          else len(points)]])
    return rings


def read_rings(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Every obstacle's ring of the map file at ``path``: all points (n, 2) in metres, and
    the number of points of each ring."""
    if path.endswith((".kml", ".zip")):
        rings = kml_rings(path) if path.endswith(".kml") else shapefile_rings(path)
        counts = np.fromiter(map(len, rings), dtype=np.int64, count=len(rings))
        return metres(np.array([p for ring in rings for p in ring], dtype=np.float64)), counts
    with open(path, encoding="utf-8") as file:
        data = json.load(file)
    if path.endswith(".geojson"):
        rings = [f["geometry"]["coordinates"][0] for f in data["features"]
                 if f["geometry"]["type"] == "Polygon"
                 and f["properties"].get("role") != "boundary"]
        to_metres = True
    elif path.endswith(".plan"):
        rings = [[[lon, lat] for lat, lon in p["polygon"]]
                 for p in data["geoFence"]["polygons"] if not p["inclusion"]]
        to_metres = True
    else:
        rings = [o["polygon"] for o in data["obstacles"]]
        to_metres = False
    counts = np.fromiter(map(len, rings), dtype=np.int64, count=len(rings))
    coords = np.array([p for ring in rings for p in ring], dtype=np.float64)
    return (metres(coords) if to_metres else coords), counts


def floor(path: str, clearance_m: float) -> tuple[int, int]:
    """Read, build, inflate and merge; the number of groups and of merged ones."""
    coords, counts = read_rings(path)
    polygons = shapely.polygons(shapely.linearrings(
        coords, indices=np.repeat(np.arange(len(counts)), counts)))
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
