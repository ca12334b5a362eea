"""The KML map format (and KMZ, zipped KML), as Google Earth, Google My Maps, QGIS and
Mission Planner write it; and KML written back.

What is read: every ``Placemark`` of the file, in a ``Document`` or nested ``Folder`` s, with

* a ``Polygon``: its ``outerBoundaryIs`` ring, and each ``innerBoundaryIs`` ring as a hole;
* a ``MultiGeometry`` (nested ones too): its Polygons as one shape of several parts (as an
  obstacle, one obstacle per part, ``<name>-1``, ``<name>-2``, ...), each of its Points as a
  point (``<name>-1``, ... when there are several);
* a ``Point``;
* its ``<name>``, and a role where the file gives one: ``ExtendedData`` with ``<Data
  name="role"><value>obstacle</value></Data>`` (or a QGIS ``SchemaData`` ``SimpleData
  name="role"``), with the roles and meanings of a GeoJSON map's ``properties.role``.

The Placemarks are handed to :func:`rover_nfs.maps.geojson.parse_geojson` as a GeoJSON
FeatureCollection, so a KML map means what the same GeoJSON would: files without roles (as
Google Earth writes them) are read by the one role rule of :mod:`rover_nfs.maps.geojson` (the
polygon containing all others is the boundary, the others obstacles, each hole of the boundary
an obstacle, points named start, home or goal those), the origin is chosen the same way, and
the same checks hold. Errors and notes name the KML's own things instead of ``features[7]``:
``Placemark 'Pond'`` with its line, or ``Folder 'Trees' > Placemark 3`` for one without a
name, and a coordinate by its ring and number (``outer boundary, coordinate 4``).

``<coordinates>`` are ``lon,lat[,alt]`` tuples separated by any whitespace (Google Earth writes
newlines and tabs); the altitude of polygon vertices is ignored. LineStrings, LinearRings
alone, Models, tracks (``gx:Track``) and other geometry are not read, and the map's notes say
which Placemarks held them. KML 2.2 (``http://www.opengis.net/kml/2.2``), the older
``http://earth.google.com/kml/2.1`` (and 2.0), no namespace at all, and the ``gx:``
extensions are all read: elements are matched by their local name. Styles, LookAt, regions,
overlays and descriptions are passed over. A KMZ (a zip, told by its magic bytes) is read from
its ``doc.kml``, else its first ``.kml`` entry; other entries (icons, overlays) are ignored.

The XML is read by lxml, with entities left unexpanded (``resolve_entities=False``), no DTD
loaded and no network: a file that declares a DOCTYPE is refused, so no entity bomb or
external entity is ever expanded or fetched. fastkml (1.4), the well-kept KML library the run
record writes its track with, was measured first and is not used here: on the 100 × 100
orchard of ``benchmarks/field_scale.py`` (9,710 Placemarks, 8 MB) it took 3 to 6 times as long
only to parse the file into its objects as :func:`parse_kml` takes to make the checked map
(runs of ``python benchmarks/field_scale.py --only kml``, which prints both, on this project's
busy 2-core machine: 3.0 s against 1.0 s, 6.7 s against 1.45 s, 8.3 s against 1.4 s). The
coordinates of all polygons are read from their text at once: a Python call per tuple cost
most of the reading.

Limits: an obstacle's own holes are refused, as in GeoJSON (only the boundary's become
obstacles); NetworkLinks are not followed, nor anything else fetched; a KMZ's KML may unpack
to at most :data:`MAX_KML_BYTES`; ground overlays, paths and 3-D models are no obstacles.

:func:`dump_kml` writes a map as KML 2.2 (with lxml, which escapes names): the boundary, each
obstacle (its id as ``<name>``), and the origin, start and goal as Points, each Placemark
with its role in ``ExtendedData``, so :func:`parse_kml` reads it back with the same shapes
(every number is written as Python reads it back, bit for bit), names and roles. A
map's notes are not written; KMZ is not written.

No I/O here: :func:`parse_kml` takes the file's bytes, :func:`dump_kml` returns the text.
"""

from __future__ import annotations

import dataclasses
import io
import itertools
import re
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin
from rover_nfs.maps.geojson import (
    GEOJSON_AXES_FIX,
    from_local_points,
    geographic_frame,
    parse_geojson,
)
from rover_nfs.maps.local_json import polygon_points
from rover_nfs.maps.model import Map
from rover_nfs.text import format_number

__all__ = ["KML_NAMESPACE", "MAX_KML_BYTES", "dump_kml", "is_kml", "parse_kml"]

KML_NAMESPACE = "http://www.opengis.net/kml/2.2"
"""The namespace :func:`dump_kml` writes (KML 2.2, OGC 07-147r2)."""

MAX_KML_BYTES = 20 * 1024 * 1024
"""Largest KML read out of a KMZ (bytes), as large as a map file may be: a zip that unpacks
to more is refused before it is unpacked further."""

_ZIP_MAGIC = b"PK\x03\x04"
#: The fix named when KML coordinates look written lat,lon.
_KML_AXES_FIX = "KML coordinates are lon,lat[,alt]: swap the two values"
#: Geometry a Placemark may hold that is not read (only said in the notes).
_OTHER_GEOMETRY = ("LineString", "LinearRing", "Model", "Track", "MultiTrack")
_COMMA = re.compile(r"\s*,\s*")  # "lon, lat": blanks around a comma separate nothing
#: A field path the GeoJSON reader gives inside a feature, after the feature's label.
_TAIL = re.compile(r"^\.geometry\.coordinates((?:\[\d+\])*)$")
_INDICES = re.compile(r"\[(\d+)\]")
_COMPONENTS = ("longitude", "latitude", "altitude")
_NO_DOCTYPE = ("a DOCTYPE in a KML file is not read (KML declares none; its entities could "
               "expand without bound or fetch other files)")


def is_kml(data: bytes) -> bool:
    """Whether ``data`` looks like KML (text starting with ``<?xml`` or ``<kml``, after an
    optional byte-order mark and blanks) or KMZ (a zip with a ``.kml`` entry).

    >>> is_kml(b'<?xml version="1.0"?><kml/>'), is_kml(b'{"type": "FeatureCollection"}')
    (True, False)
    """
    if data.startswith(_ZIP_MAGIC):
        try:
            with zipfile.ZipFile(io.BytesIO(data)) as archive:
                return any(name.lower().endswith(".kml") for name in archive.namelist())
        except (zipfile.BadZipFile, OSError):
            return False
    head = data[:512].lstrip(b"\xef\xbb\xbf").lstrip()
    return head.startswith((b"<?xml", b"<kml"))


@dataclass
class _Ring:
    """A ring as the file holds it: its ``<coordinates>`` text and that element's line."""

    text: str
    line: int | None


@dataclass
class _Shape:
    """One Placemark's part handed over as one GeoJSON feature, and how to name its places."""

    label: str  # Placemark 'Pond', or Folder 'Trees' > Placemark 3
    line: int | None  # the Placemark's
    kind: str  # "Point", "Polygon" or "MultiPolygon"
    properties: dict[str, Any]  # the GeoJSON feature's: name, role
    #: The rings of each polygon part (outer first), or the Point's one "ring".
    parts: list[list[_Ring]] = field(default_factory=list)

    def noted(self) -> str:
        """The label with its line, for notes and sources."""
        return self.label if self.line is None else f"{self.label} (line {self.line})"


def parse_kml(data: bytes, *, source: str | None = None, origin: GeoOrigin | None = None
              ) -> Map:
    """A :class:`Map` from the bytes of a KML or KMZ file (see the module docstring).

    Parameters
    ----------
    data
        The file's bytes: KML in any XML encoding, or a KMZ (zip).
    source
        File name put into errors; ``None`` for in-memory data.
    origin
        The geographic point of local (0, 0); overrides an ``origin`` Placemark.

    Raises
    ------
    MapError
        For a KMZ without a ``.kml`` inside, XML that is not well formed (with the line and
        column), a file that is not KML, a Placemark with a bad coordinate (with its name,
        line and the value), and every error of the GeoJSON reader (a self-intersecting
        polygon, ...), named by Placemark.

    >>> m = parse_kml(b'''<kml xmlns="http://www.opengis.net/kml/2.2"><Document>
    ... <Placemark><name>Home</name><Point><coordinates>5.0,52.0</coordinates></Point>
    ... </Placemark></Document></kml>''')
    >>> m.start, m.start_source
    ((0.0, 0.0), "the start point, Placemark 'Home' (line 2)")
    """
    try:
        return _parse(data, origin)
    except MapError as err:
        raise err.with_source(source) if source else err from None


def _parse(data: bytes, origin: GeoOrigin | None) -> Map:
    if data.startswith(_ZIP_MAGIC):
        data = _kml_of_kmz(data)
    elif not data[:512].lstrip(b"\xef\xbb\xbf").lstrip().startswith((b"<", b"\xff\xfe",
                                                                       b"\xfe\xff")):
        raise MapError("not KML: a KML file is XML, starting with <?xml or <kml (a KMZ is a "
                       "zip)", line=1)
    shapes, skipped, document_name = _read_tree(data)
    features = _features(shapes)
    notes = []
    if skipped:
        notes.append("not read (only Polygons and Points are): " + "; ".join(
            f"{what} of {len(where)} Placemark{'s' if len(where) > 1 else ''} "
            f"({', '.join(where[:3])}{', ...' if len(where) > 3 else ''})"
            for what, where in skipped.items()))
    if not features:
        raise MapError("no Placemark with a Polygon or Point: nothing to make a map of"
                       + (f" ({notes[0]})" if notes else ""))
    # Each feature's label unique (two Placemarks 'Tree' on one line of a file written
    # without line breaks), so that an error is put back on the right one.
    seen: dict[str, int] = {}
    for shape in shapes:
        count = seen[shape.noted()] = seen.get(shape.noted(), 0) + 1
        if count > 1:
            shape.label = f"{shape.label} #{count}"
    labels = [shape.noted() for shape in shapes]
    top: dict[str, Any] = {"type": "FeatureCollection", "features": features}
    if document_name:
        top["name"] = document_name
    try:
        read = parse_geojson(top, origin=origin, labels=labels)
    except MapError as err:
        raise _in_kml_terms(err, shapes) from None
    return dataclasses.replace(read, notes=(*read.notes, *notes))


def _read_tree(data: bytes) -> tuple[list[_Shape], dict[str, list[str]], str | None]:
    """The shapes of every Placemark, what was not read (kind -> the Placemarks that held
    it), and the Document's name. The element tree is freed on return: it takes several times
    the file's size."""
    root = _xml_root(data)
    shapes: list[_Shape] = []
    skipped: dict[str, list[str]] = {}
    for placemark, label, name in _placemarks(root):
        _read_placemark(placemark, label, name, shapes, skipped)
    return shapes, skipped, _child_text(_child(root, "Document"), "name")


def _kml_of_kmz(data: bytes) -> bytes:
    """The KML inside a KMZ: ``doc.kml``, else the first ``.kml`` entry."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            entries = [info for info in archive.infolist() if not info.is_dir()]
            kml = [info for info in entries if info.filename.lower().endswith(".kml")]
            if not kml:
                held = ", ".join(info.filename for info in entries[:5]) or "nothing"
                raise MapError(f"a KMZ (zip) without a .kml file inside (it holds {held})")
            chosen = next((info for info in kml if info.filename.lower() == "doc.kml"), kml[0])
            if chosen.file_size > MAX_KML_BYTES:
                raise MapError(f"the KMZ's {chosen.filename} unpacks to {chosen.file_size} "
                               f"bytes, more than the limit of {MAX_KML_BYTES} bytes")
            with archive.open(chosen) as entry:
                # One byte over the limit tells an entry whose header understates its size.
                text = entry.read(MAX_KML_BYTES + 1)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError,
            NotImplementedError) as err:
        raise MapError(f"not a readable KMZ (zip) file ({err})") from None
    if len(text) > MAX_KML_BYTES:
        raise MapError(f"the KMZ's {chosen.filename} unpacks to more than the limit of "
                       f"{MAX_KML_BYTES} bytes")
    return text


def _xml_root(data: bytes) -> Any:
    """The root element of the KML, parsed safely (see the module docstring)."""
    from lxml import etree  # here: a plan from any other format need not import it

    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                             huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as err:
        line, column = err.position
        if "amplification" in err.msg:  # libxml2's own guard against entity bombs
            raise MapError(_NO_DOCTYPE, line=line) from None
        reason = re.sub(r", line \d+, column \d+$", "", err.msg)  # said by line= and here
        raise MapError(f"not well-formed XML: {reason} (column {column})", line=line) from None
    if root is None:
        raise MapError("not KML: the file holds no XML element")
    if root.getroottree().docinfo.doctype:
        raise MapError(_NO_DOCTYPE, line=1)
    if _local(root) != "kml":
        raise MapError(f"not KML: the root element is <{_local(root)}>, not <kml>",
                       line=root.sourceline)
    return root


#: Tag -> local name, filled as tags are met: a file has a few dozen kinds of tag, and
#: tens of thousands of elements.
_LOCAL_NAMES: dict[object, str] = {}


def _local(element: Any) -> str:
    """The local name of an element's tag (``{ns}Placemark`` -> ``Placemark``); comments and
    processing instructions have none."""
    tag = element.tag
    try:
        return _LOCAL_NAMES[tag]
    except KeyError:
        name = "" if not isinstance(tag, str) else tag.rpartition("}")[2]
        _LOCAL_NAMES[tag] = name
        return name


def _text(element: Any) -> str:
    """The text of an element (with that of its children, if it has any)."""
    return "".join(element.itertext()) if len(element) else (element.text or "")


def _child(element: Any, name: str) -> Any:
    if element is None:
        return None
    return next((child for child in element if _local(child) == name), None)


def _child_text(element: Any, name: str) -> str | None:
    """The stripped text of ``element``'s child ``name``, or ``None`` when it has none."""
    child = _child(element, name)
    text = None if child is None else _text(child).strip()
    return text or None


def _placemarks(root: Any) -> Iterator[tuple[Any, str, str | None]]:
    """Every Placemark in document order, with its label (``Placemark 'Pond'``, or for one
    without a name ``Folder 'Trees' > Placemark 3``: its number among its parent's) and its
    name."""

    def walk(container: Any, folders: tuple[str, ...]) -> Iterator[tuple[Any, str, str | None]]:
        number = 0
        for child in container:
            name = _local(child)
            if name == "Placemark":
                number += 1
                own = _child_text(child, "name")
                if own is not None:
                    yield child, f"Placemark {own!r}", own
                else:
                    yield child, " > ".join([*folders, f"Placemark {number}"]), None
            elif name in ("Document", "Folder"):
                folder_name = _child_text(child, "name")
                inner = folders if name == "Document" else (
                    *folders, f"Folder {folder_name!r}" if folder_name else "Folder")
                yield from walk(child, inner)

    yield from walk(root, ())


def _role(extended: Any) -> str | None:
    """The ``role`` of a Placemark's ExtendedData (``Data`` or QGIS's ``SimpleData``)."""
    for element in extended.iter("{*}Data", "Data"):
        if element.get("name") == "role":
            return _child_text(element, "value")
    for element in extended.iter("{*}SimpleData", "SimpleData"):
        if element.get("name") == "role":
            return _text(element).strip() or None
    return None


def _read_placemark(placemark: Any, label: str, name: str | None, shapes: list[_Shape],
                    skipped: dict[str, list[str]]) -> None:
    """The shapes of one Placemark (none, one, or one per Point), and what it held that is not
    read."""
    role = None
    line = placemark.sourceline
    polygons: list[list[_Ring]] = []
    points: list[_Ring] = []
    other: list[str] = []
    for child in placemark:
        if _local(child) == "ExtendedData":
            role = _role(child)
        else:
            _collect_geometry(child, label, polygons, points, other)
    where = label if line is None else f"{label} (line {line})"
    for what in dict.fromkeys(other):
        skipped.setdefault(what, []).append(where)
    properties: dict[str, Any] = {}
    if name is not None:
        properties["name"] = name
    if role is not None:
        properties["role"] = role
    if polygons:
        shapes.append(_Shape(label, line, "Polygon" if len(polygons) == 1 else "MultiPolygon",
                             properties, polygons))
    several = len(points) > 1
    for k, ring in enumerate(points, start=1):
        point_properties = dict(properties)
        if several and name is not None:
            point_properties["name"] = f"{name}-{k}"
        shapes.append(_Shape(f"{label} point {k}" if several else label, line, "Point",
                             point_properties, [[ring]]))


def _features(shapes: list[_Shape]) -> list[dict[str, Any]]:
    """The GeoJSON feature of each shape, its coordinates read from the KML's text."""
    # The polygons' rings all at once (a Point's tuple may be a polygon's width plus an
    # altitude, and there are few Points).
    rings = [ring for shape in shapes if shape.kind != "Point"
             for rings in shape.parts for ring in rings]
    read = _plain_positions(rings)
    if read is None:  # something is not plain: ring by ring, the first bad tuple is named
        read = [_positions(ring, shape, p, r) for shape in shapes if shape.kind != "Point"
                for p, rings in enumerate(shape.parts) for r, ring in enumerate(rings)]
    polygon_rings = iter(read)
    features = []
    for shape in shapes:
        if shape.kind == "Point":
            positions = _positions(shape.parts[0][0], shape, 0, 0)
            if len(positions) != 1:
                raise _coordinate_error(shape, 0, 0, "a Point needs exactly one "
                                        f"lon,lat[,alt] tuple, not {len(positions)}",
                                        value=shape.parts[0][0].text.strip())
            geometry = {"type": "Point", "coordinates": positions[0]}
            features.append({"type": "Feature", "properties": shape.properties,
                             "geometry": geometry})
            continue
        coordinates = [[next(polygon_rings) for _ in rings] for rings in shape.parts]
        if shape.kind == "Polygon":
            geometry = {"type": "Polygon", "coordinates": coordinates[0]}
        else:
            geometry = {"type": "MultiPolygon", "coordinates": coordinates}
        features.append({"type": "Feature", "properties": shape.properties,
                         "geometry": geometry})
    return features


def _collect_geometry(element: Any, label: str, polygons: list[list[_Ring]],
                      points: list[_Ring], other: list[str]) -> None:
    """The Polygons and Points of a Placemark's geometry element (through MultiGeometry)."""
    name = _local(element)
    if name == "Polygon":
        rings = []
        for boundary in element:
            which = _local(boundary)
            if which in ("outerBoundaryIs", "innerBoundaryIs"):
                for ring in boundary:
                    if _local(ring) == "LinearRing":
                        rings.append((which == "outerBoundaryIs", _coordinates(ring)))
        # The outer ring first, whatever order the file wrote them in.
        rings.sort(key=lambda pair: not pair[0])
        if not rings or not rings[0][0]:
            raise MapError("a Polygon without an outerBoundaryIs LinearRing", field=label,
                           line=element.sourceline)
        polygons.append([ring for _, ring in rings])
    elif name == "Point":
        points.append(_coordinates(element))
    elif name == "MultiGeometry":
        for child in element:
            _collect_geometry(child, label, polygons, points, other)
    elif name in _OTHER_GEOMETRY:
        other.append("gx:" + name if "Track" in name else name)


def _coordinates(element: Any) -> _Ring:
    child = _child(element, "coordinates")
    if child is None:
        return _Ring("", element.sourceline)
    return _Ring(_text(child), child.sourceline)


def _plain_positions(rings: list[_Ring]) -> list[list[list[float]]] | None:
    """The ``[lon, lat]`` positions of every polygon ring (altitudes dropped: a polygon's
    vertices have none that is read), read from all their texts at once; or ``None`` when any
    tuple is not plainly ``a,b`` numbers, or all plainly ``a,b,c``, for :func:`_positions` to
    read ring by ring and name the bad one. An orchard of 10,000 trees has over 100,000
    tuples: a Python call for each cost most of the reading."""
    texts = [ring.text for ring in rings]
    # Blanks around a comma ("lon, lat") leave a tuple with another number of commas, or an
    # empty value once the tuples are joined: either sends the file the ring-by-ring way.
    tuples = " ".join(texts).split()
    commas = set(map(str.count, tuples, itertools.repeat(",", len(tuples))))
    if commas not in ({1}, {2}):  # every tuple lon,lat, or every one lon,lat,alt
        return None
    width = commas.pop() + 1
    try:
        values = np.array(list(map(float, ",".join(tuples).split(","))))
    except ValueError:
        return None
    rows: list[list[float]] = values.reshape(-1, width)[:, :2].tolist()
    out, start = [], 0
    # A ring of n tuples has n * (width - 1) commas.
    for end in itertools.accumulate(c // (width - 1) for c in map(str.count, texts,
                                                                  itertools.repeat(","))):
        out.append(rows[start:end])
        start = end
    return out


def _positions(ring: _Ring, shape: _Shape, part: int, index: int) -> list[list[float]]:
    """The ``[lon, lat]`` or ``[lon, lat, alt]`` positions of one ``<coordinates>`` text, or
    an error naming the first tuple that is none (its value, its line)."""
    out = []
    for i, item in enumerate(_COMMA.sub(",", ring.text).split()):
        parts = item.split(",")
        if not 2 <= len(parts) <= 3:
            raise _coordinate_error(shape, part, index, f"coordinate {i + 1} has {len(parts)} "
                                    "value(s): expected lon,lat or lon,lat,alt", value=item,
                                    tuple_index=i)
        try:
            out.append([float(value) for value in parts])
        except ValueError:
            raise _coordinate_error(shape, part, index, f"coordinate {i + 1} is not a number "
                                    "(expected lon,lat[,alt] in degrees)", value=item,
                                    tuple_index=i) from None
    return out


def _ring_words(shape: _Shape, part: int, index: int) -> str:
    """``outer boundary``, ``inner boundary 2``, ``polygon 3 outer boundary``, or ``Point``."""
    if shape.kind == "Point":
        return "Point"
    ring = "outer boundary" if index == 0 else f"inner boundary {index}"
    return f"polygon {part + 1} {ring}" if shape.kind == "MultiPolygon" else ring


def _tuple_line(ring: _Ring, tuple_index: int) -> int | None:
    """The line of the ``tuple_index``-th tuple of a ``<coordinates>`` text."""
    if ring.line is None:
        return None
    text = _COMMA.sub(",", ring.text)
    for k, found in enumerate(re.finditer(r"\S+", text)):
        if k == tuple_index:
            return ring.line + text.count("\n", 0, found.start())
    return ring.line


def _coordinate_error(shape: _Shape, part: int, index: int, reason: str, *, value: object,
                      tuple_index: int | None = None) -> MapError:
    ring = shape.parts[part][index]
    line = ring.line if tuple_index is None else _tuple_line(ring, tuple_index)
    return MapError(reason, field=f"{shape.label} {_ring_words(shape, part, index)}",
                    line=line, value=value)


def _in_kml_terms(err: MapError, shapes: list[_Shape]) -> MapError:
    """An error of the GeoJSON reader, whose field starts with a feature's label (what
    ``labels`` gave it), said in the KML's terms: the Placemark, its ring and coordinate, and
    the line."""
    reason = err.reason.replace(GEOJSON_AXES_FIX, _KML_AXES_FIX).replace(
        "(positions are [lon, lat])", "(KML coordinates are lon,lat)").replace(
        "properties.role", "an ExtendedData role")
    text = err.field or ""
    shape = max((s for s in shapes if text.startswith(s.noted())), key=lambda s: len(s.noted()),
                default=None)
    kept = {"value": err.value} if err.has_value else {}
    if shape is None:
        return MapError(reason, field=err.field, line=err.line, **kept)
    tail = text[len(shape.noted()):]
    found = _TAIL.match(tail)
    if found is None:
        words = {".properties.role": " ExtendedData role"}.get(tail, "")
        return MapError(reason, field=shape.label + words, line=shape.line, **kept)
    # A Point's path ends in [component]; a Polygon's in [ring][position][component], a
    # MultiPolygon's starts with [part].
    indices = [int(i) for i in _INDICES.findall(found[1])]
    if not indices and shape.kind != "Point":  # the whole shape (an obstacle with holes)
        return MapError(reason, field=shape.label, line=shape.line, **kept)
    if len(indices) == 1 and shape.kind == "MultiPolygon":
        return MapError(reason, field=f"{shape.label} polygon {indices[0] + 1}",
                        line=shape.parts[min(indices[0], len(shape.parts) - 1)][0].line,
                        **kept)
    if shape.kind == "Point":
        indices = [0, 0, 0, *indices]
    elif shape.kind == "Polygon":
        indices = [0, *indices]
    part = min(indices[0], len(shape.parts) - 1) if indices else 0
    index = min(indices[1], len(shape.parts[part]) - 1) if len(indices) > 1 else 0
    ring = shape.parts[part][index]
    where = f"{shape.label} {_ring_words(shape, part, index)}"
    line = ring.line
    if len(indices) > 2 and shape.kind != "Point":
        where += f", coordinate {indices[2] + 1}"
        line = _tuple_line(ring, indices[2])
    if len(indices) > 3 and indices[3] < len(_COMPONENTS):
        where += f" ({_COMPONENTS[indices[3]]})"
    return MapError(reason, field=where, line=line, **kept)


# --- writing -------------------------------------------------------------------------------


def _number(value: float) -> str:
    """``value`` as the shortest text that reads back as the same float, never with an
    exponent (which KML readers need not take): 12 decimals for the rare tiny value."""
    text = repr(float(value))
    return text if "e" not in text else format_number(value, ".12f")


def dump_kml(map: Map) -> str:
    """``map`` as KML 2.2 text; needs ``map.origin`` (see the module docstring).

    Raises
    ------
    MapError
        If the map has no origin: without one, local metres have no latitude/longitude.
    """
    from lxml import etree

    frame = geographic_frame(map, "KML")
    ns = f"{{{KML_NAMESPACE}}}"
    root = etree.Element(ns + "kml", nsmap={None: KML_NAMESPACE})
    document = etree.SubElement(root, ns + "Document")
    if map.name is not None:
        etree.SubElement(document, ns + "name").text = map.name

    def placemark(name: str, role: str) -> Any:
        element = etree.SubElement(document, ns + "Placemark")
        etree.SubElement(element, ns + "name").text = name
        data = etree.SubElement(etree.SubElement(element, ns + "ExtendedData"), ns + "Data",
                                name="role")
        etree.SubElement(data, ns + "value").text = role
        return element

    def point(name: str, role: str, lat_deg: float, lon_deg: float, alt_m: float | None
              ) -> None:
        shape = etree.SubElement(placemark(name, role), ns + "Point")
        text = f"{_number(lon_deg)},{_number(lat_deg)}" + (
            "" if alt_m is None else f",{_number(alt_m)}")
        etree.SubElement(shape, ns + "coordinates").text = text

    o = frame.origin
    point("origin", "origin", o.lat_deg, o.lon_deg, o.alt_m)
    polygons = [("boundary", "boundary", map.boundary, "boundary")] if map.boundary else []
    polygons += [(obstacle.id, "obstacle", obstacle.polygon, f"obstacles[{i}]")
                 for i, obstacle in enumerate(map.obstacles)]
    rings = [polygon_points(polygon, path) for _, _, polygon, path in polygons]
    # Every vertex in one conversion: one per obstacle took seconds for 10,000 trees.
    degrees = iter(from_local_points(frame, [(x, y) for ring in rings for x, y in ring]))
    for (name, role, _, _), ring in zip(polygons, rings, strict=True):
        positions = [f"{_number(lon)},{_number(lat)}" for lat, lon in itertools.islice(
            degrees, len(ring))]
        shape = etree.SubElement(placemark(name, role), ns + "Polygon")
        linear = etree.SubElement(etree.SubElement(shape, ns + "outerBoundaryIs"),
                                  ns + "LinearRing")
        etree.SubElement(linear, ns + "coordinates").text = " ".join([*positions,
                                                                       positions[0]])
    for role, local in (("start", map.start), ("goal", map.goal)):
        if local is not None:
            ((lat_deg, lon_deg),) = from_local_points(frame, [local])
            point(role, role, lat_deg, lon_deg, None)
    text: str = etree.tostring(root, encoding="unicode", pretty_print=True)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + text
