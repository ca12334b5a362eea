"""The ESRI shapefile map format, as farm-management software and QGIS export it.

A shapefile is a set of files with one stem: ``field.shp`` (the shapes), ``field.shx`` (their
index), ``field.dbf`` (one attribute record per shape), and usually ``field.prj`` (the
coordinate system, as WKT) and ``field.cpg`` (the text encoding of the ``.dbf``). They come
as a ``.zip`` (the files at its top or in a folder inside it) or as a ``.shp`` with the others
beside it. A ``.shx`` and a ``.dbf`` are required; an error names the one that is missing.

**Layers.** Every shapefile (layer) in a zip is read: a field boundary, the obstacles and a
home point are often three layers of one export. Layers are read in the order of their paths,
records in file order; layers of PolyLine (tracks, AB lines) or MultiPatch shapes are not
read, and the map's notes say so, as they say which layers were read.

**Shapes.** Polygon, PolygonZ and PolygonM records become polygons (Z and M values are
ignored). ESRI writes outer rings clockwise and holes counter-clockwise, and a record with
several outer rings has several parts: the rings are grouped into parts by pyshp's
``organize_polygon_rings`` and written as a GeoJSON Polygon or MultiPolygon, each ring
reversed to RFC 7946's right-hand rule (a record of one ring is its exterior, whatever its
direction). A field's holes become obstacles, as GeoJSON's boundary holes do; an obstacle
with holes is refused, as in GeoJSON. Point and PointZ/M records become points; a MultiPoint
record gives one point per member. Records with no shape (null) are skipped and noted.
PolyLine layers are not read.

**Reading.** pyshp (pure Python, no GDAL to install) reads every layer, except that a plain
Polygon or Point layer is read straight from the bytes, its shapes from the ``.shp`` by the
``.shx`` offsets (:func:`_plain_shapes`) and its NAME and ROLE text from the ``.dbf``
(:func:`_plain_table`), each tested equal to pyshp's reading: pyshp took 0.25 s for an
orchard of 10,000 trees, and its import another 0.05 s. Anything not plainly such a layer
(another shape type, a null shape, a deleted record, a length that does not add up, text
that does not decode) is pyshp's to read, whose errors then name the damage.

**Attributes.** A field named ``NAME`` (any case; the ``.dbf`` keeps field names of up to 10
characters, usually upper case) gives the record's name, one named ``ROLE`` (any case; its
value in any case) its role: ``boundary``, ``obstacle``, ``start``, ``goal`` or ``origin``,
as a GeoJSON feature's ``role``. Other fields are not read (nor decoded). The ``.dbf``'s
text is decoded as its ``.cpg`` says (``UTF-8``, ``1252``, ``ANSI 1252``, ``ISO 88591``,
...); without a ``.cpg`` as UTF-8, else, when that fails, as Windows-1252 (said in the notes).

**Coordinates.** The ``.prj`` is read with pyproj (the WGS 84 text QGIS and ArcGIS write is
known without it): WGS 84 longitude/latitude is taken as it is; any other coordinate system
PROJ knows (UTM zones, national grids such as the British National Grid EPSG:27700 or New
Zealand's EPSG:2193, other datums) is transformed to WGS 84 longitude/latitude. A ``.prj``
that PROJ cannot read, or a system it cannot transform to WGS 84 (a local engineering
system), is an error. Without a ``.prj`` the coordinates are taken as WGS 84 longitude
/latitude only if they plainly are (longitudes within ±180°, latitudes within ±90°, all within
:data:`NO_PRJ_MAX_SPAN_DEG` of each other), and the notes say so; otherwise the error asks
for the ``.prj``.

**The map.** The records are translated into a GeoJSON FeatureCollection and read by
:func:`rover_nfs.maps.geojson.parse_geojson`, so that shapefiles follow the same role rule
for files without roles (the polygon containing all others is the boundary, the others are
obstacles, points named start/home and goal are those), the same naming, checks and choice of
origin. Errors and notes name the shapefile's own things instead of GeoJSON's:
``field.shp record 12 'Pond' part 2`` (records counted from 0, as GDAL and QGIS number a
shapefile's features, parts and points from 1).

Shapefiles are read, not written.

No I/O here: :func:`parse_shapefile` takes the files' bytes (:func:`rover_nfs.maps.io.load_map`
reads them).
"""

from __future__ import annotations

import codecs
import io
import itertools
import math
import posixpath
import re
import struct
import warnings
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from rover_nfs.errors import MapError
from rover_nfs.maps.geojson import parse_geojson
from rover_nfs.maps.model import Map

if TYPE_CHECKING:
    from rover_nfs.geodesy import GeoOrigin

__all__ = ["MAX_UNZIPPED_BYTES", "NO_PRJ_MAX_SPAN_DEG", "SIDECAR_EXTENSIONS", "parse_shapefile"]

MAX_UNZIPPED_BYTES = 200 * 1024 * 1024
"""Most bytes the files of a zipped shapefile may hold once unpacked: ten times a map file's
limit, so that a zip of a real field always opens and a zip bomb never does."""

NO_PRJ_MAX_SPAN_DEG = 1.0
"""Without a ``.prj``, the widest span (degrees, in longitude and in latitude) of coordinates
taken as longitude/latitude: a field spans far less. Coordinates in metres of a small local
system (0 to 150, say) lie within ±90 too, but span far more than this."""

SIDECAR_EXTENSIONS = (".shx", ".dbf", ".prj", ".cpg")
"""The files read beside a ``.shp`` (same stem, extension in any case)."""

#: ESRI's file code, the first four bytes (big-endian) of every .shp and .shx.
_SHAPEFILE_CODE = 9994
#: The files of one shapefile, by extension (lower case); .shp, .shx and .dbf are required.
_SIDECARS = {".shx": "the shape index", ".dbf": "the attribute table"}
_POLYGON_TYPES = {5: "Polygon", 15: "PolygonZ", 25: "PolygonM"}
_POINT_TYPES = {1: "Point", 11: "PointZ", 21: "PointM"}
_MULTIPOINT_TYPES = {8: "MultiPoint", 18: "MultiPointZ", 28: "MultiPointM"}
_NOT_READ_TYPES = {3: "PolyLine", 13: "PolyLineZ", 23: "PolyLineM", 31: "MultiPatch"}
_NULL_SHAPE = 0
#: .cpg texts that are not codec names Python knows, and the codec each means.
_CPG_NAMES = {"ansi 1252": "cp1252", "iso 88591": "latin-1", "88591": "latin-1",
              "iso 88592": "iso8859-2", "utf8": "utf-8", "65001": "utf-8"}
#: The .prj QGIS, ArcGIS and GDAL write for WGS 84 longitude/latitude (PROJ's WKT1_ESRI of
#: EPSG:4326), known without asking PROJ: importing pyproj and reading the text cost a tenth
#: of a second, a fifth of a one-shot plan's floor.
_WGS84_PRJ = frozenset({
    'GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]],'
    'PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]]'})
#: The fix named whenever the coordinate system is missing or cannot be used.
_PRJ_FIX = ("export the layer with its .prj (QGIS and farm software write one), or in "
            "WGS 84 (EPSG:4326)")


@dataclass
class _Layer:
    """One shapefile of the set: its path (in the zip, or the file's name) and its files."""

    path: str
    files: dict[str, bytes]  # extension (lower case) -> bytes
    #: Whether the layer is one of a zip's: then its records are named with its file name.
    zipped: bool = True

    @property
    def name(self) -> str:
        return posixpath.basename(self.path)

    @property
    def record_prefix(self) -> str:
        """What names a record of the layer before its number: ``field.shp record ``."""
        return f"{self.name + ' ' if self.zipped else ''}record "

    @property
    def field(self) -> str | None:
        """Where an error about the whole layer is: its path in the zip (a ``.shp`` named by
        the user is the error's source already)."""
        return self.path if self.zipped else None

    @property
    def title(self) -> str:
        """The layer as a sentence names it."""
        return self.name if self.zipped else "the .shp"


@dataclass
class _Record:
    """One feature written from a record: where it came from, and how to map GeoJSON paths
    inside its geometry back to the record's parts and points."""

    label: str  # ``field.shp record 12 'Pond'``
    name: str | None
    role_field: str | None
    #: For polygons: (part index in GeoJSON, ring index) -> (the record's part, its length).
    rings: dict[tuple[int, int], tuple[int, int]] = field(default_factory=dict)
    multipolygon: bool = False


@dataclass
class _Collection:
    features: list[dict[str, Any]] = field(default_factory=list)
    records: list[_Record] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def parse_shapefile(name: str, files: Mapping[str, bytes], *, source: str | None = None,
                    origin: GeoOrigin | None = None) -> Map:
    """A :class:`Map` from a shapefile (see the module docstring).

    Parameters
    ----------
    name
        The file the user named, a key of ``files``: a ``.zip`` holding the shapefile(s), or
        a ``.shp``.
    files
        File name -> bytes: the ``.zip``, or the ``.shp`` and the files beside it that share
        its stem (``field.shx``, ``field.dbf``, ``field.prj``, ``field.cpg``).
    source
        File name put into errors; ``None`` for in-memory data.
    origin
        The geographic point of local (0, 0), as :func:`~rover_nfs.maps.geojson.parse_geojson`
        takes it.
    """
    try:
        layers = _layers(name, files)
        collection = _Collection()
        for layer in layers:
            _read_layer(layer, collection)
        if not collection.features:
            raise MapError("no polygon or point records to read"
                           + (f" ({'; '.join(collection.notes)})" if collection.notes else ""))
        stem = posixpath.splitext(layers[0].name if len(layers) == 1 else
                                  posixpath.basename(name))[0]
        data = {"type": "FeatureCollection", "name": stem, "features": collection.features}
        try:
            read = parse_geojson(data, origin=origin)
        except MapError as err:
            raise _in_file_terms(err, collection.records) from None
        return replace(
            read,
            origin_source=_relabel(read.origin_source, collection.records),
            start_source=_relabel(read.start_source, collection.records),
            goal_source=_relabel(read.goal_source, collection.records),
            notes=(*collection.notes,
                   *(_relabel(n, collection.records) or n for n in read.notes)))
    except MapError as err:
        raise err.with_source(source) if source else err from None


# --- the files ------------------------------------------------------------------------------


def _layers(name: str, files: Mapping[str, bytes]) -> list[_Layer]:
    """Every shapefile in ``files`` (unpacked first when ``name`` is a zip), with its files."""
    if name.lower().endswith(".zip"):
        members = _unzip(files[name])
        where = "in the zip"
    else:
        members = dict(files)
        where = "beside it"
    by_stem: dict[str, dict[str, bytes]] = {}
    shp_paths: dict[str, str] = {}
    for path, data in members.items():
        stem, ext = posixpath.splitext(path)
        by_stem.setdefault(stem.lower(), {})[ext.lower()] = data
        if ext.lower() == ".shp":
            shp_paths[stem.lower()] = path
    if not shp_paths:
        if where != "in the zip":
            raise MapError("not a shapefile: name its .shp, or a .zip that holds it")
        listed = ", ".join(sorted(members)[:8]) + (", ..." if len(members) > 8 else "")
        raise MapError(f"the zip holds no shapefile (.shp): it holds {listed or 'nothing'}; "
                       "zip the layer's .shp with its .shx, .dbf and .prj")
    layers = []
    for stem_key in sorted(shp_paths):
        path = shp_paths[stem_key]
        layer = _Layer(path, by_stem[stem_key], zipped=where == "in the zip")
        for ext, what in _SIDECARS.items():
            if ext not in layer.files:
                sidecar = posixpath.splitext(layer.name)[0] + ext
                raise MapError(f"{layer.title} has no {sidecar} ({what}) {where}: a shapefile "
                               f"is the .shp with its .shx and .dbf (and .prj); "
                               + ("zip them together" if where == "in the zip" else
                                  "keep them in one folder"),
                               field=layer.field)
        layers.append(layer)
    return layers


def _unzip(data: bytes) -> dict[str, bytes]:
    """The files of the zip ``data`` by path (folders and macOS's resource forks left out)."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except _ZIP_ERRORS as err:
        raise MapError(f"not a zip archive, or a damaged one ({_short(err)})") from None
    with archive:
        infos = [i for i in archive.infolist()
                 if not i.is_dir() and not _macos_fork(i.filename.replace("\\", "/"))]
        total = sum(i.file_size for i in infos)
        if total > MAX_UNZIPPED_BYTES:
            raise MapError(f"the zip's files hold {total} bytes unpacked, more than the limit "
                           f"of {MAX_UNZIPPED_BYTES} bytes")
        out: dict[str, bytes] = {}
        for info in infos:
            try:
                # Read one byte past the size the zip states: a member that says less than it
                # holds is not unpacked past the limit.
                with archive.open(info) as member:
                    content = member.read(info.file_size + 1)
            except (*_ZIP_ERRORS, RuntimeError) as err:  # RuntimeError: encrypted
                raise MapError(f"cannot unpack {info.filename} from the zip "
                               f"({_short(err)})") from None
            if len(content) > info.file_size:
                raise MapError(f"{info.filename} in the zip holds more than the size it states")
            # Some Windows zip tools write folders with backslashes.
            out[info.filename.replace("\\", "/")] = content
    return out


#: What zipfile raises on a damaged archive (found by fuzzing): NotImplementedError for an
#: unknown compression, zlib.error for damaged deflated data, UnicodeDecodeError for a name.
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, zlib.error,
               ValueError, OSError, EOFError, UnicodeDecodeError)


def _macos_fork(path: str) -> bool:
    """macOS's zip adds ``__MACOSX/`` and ``._name`` files (resource forks): no layers."""
    return path.startswith("__MACOSX/") or posixpath.basename(path).startswith("._")


# --- one layer ------------------------------------------------------------------------------


def _read_layer(layer: _Layer, collection: _Collection) -> None:
    """The records of one layer, as GeoJSON features, added to ``collection``."""
    for ext in (".shp", ".shx"):
        head = layer.files[ext][:4]
        if len(head) < 4 or struct.unpack(">i", head)[0] != _SHAPEFILE_CODE:
            raise MapError(f"not a shapefile's {ext} (its file code is not {_SHAPEFILE_CODE})",
                           field=_file_name(layer, ext))
    encoding = _encoding(layer)
    plain = _plain_shapes(layer.files[".shp"], layer.files[".shx"])
    table = None if plain is None else _plain_table(layer.files[".dbf"], encoding or "utf-8")
    if plain is not None and table is not None:
        shape_type, geometry = plain
    else:
        with warnings.catch_warnings(record=True) as warned:
            # pyshp warns of damage it reads past (a bad deletion flag, a missing end byte):
            # a note, not a line on the user's terminal.
            warnings.simplefilter("always")
            shape_type, table, geometry = _read_files(
                layer, encoding, None if plain is None else plain[1], collection)
        if warned:
            collection.notes.append(f"{layer.name} may be damaged (pyshp read past: "
                                    f"{_short(warned[0].message)})")
    type_name = {**_POLYGON_TYPES, **_POINT_TYPES, **_MULTIPOINT_TYPES,
                 **_NOT_READ_TYPES}.get(shape_type, f"shape type {shape_type}")
    if shape_type in _NOT_READ_TYPES or shape_type not in (
            *_POLYGON_TYPES, *_POINT_TYPES, *_MULTIPOINT_TYPES):
        collection.notes.append(f"{layer.name} not read: its records are {type_name}s (only "
                                "polygons and points are read)")
        return
    records = table.values
    if len(records) != len(geometry.parts):
        raise MapError(f"{layer.title} has {len(geometry.parts)} shapes but "
                       f"{_file_name(layer, '.dbf')} {len(records)} records: the files are "
                       "not of one shapefile", field=layer.field)
    names, roles = _field_names(table.fields, "NAME"), _field_names(table.fields, "ROLE")
    # The values are those of the NAME and ROLE fields, in the order of the file's fields.
    order = [name for name in table.fields if name in (*names, *roles)]
    name_at = [order.index(key) for key in names]
    role_at = [order.index(key) for key in roles]
    xs, ys, nulls = geometry.xs, geometry.ys, geometry.nulls
    to_lonlat, crs_text = _lonlat_transform(layer, xs, ys)
    lons, lats = to_lonlat(xs, ys)
    # [lon, lat] lists made in one call: GeoJSON positions, shared by the rings that slice them.
    positions = np.column_stack([lons, lats]).tolist()
    offset = 0
    counts = {"polygon": 0, "point": 0}
    prefix = layer.record_prefix
    for index, (parts, record) in enumerate(zip(geometry.parts, records, strict=True)):
        n = geometry.counts[index]
        if n == 0:
            continue
        lonlat = positions[offset:offset + n]
        offset += n
        name = _text(record, name_at)
        role = _text(record, role_at)
        label = f"{prefix}{index}" + (f" {name!r}" if name else "")
        properties: dict[str, Any] = {} if name is None else {"name": name}
        if role is not None:
            properties["role"] = role.lower()
        entry = _Record(label, name, roles[0] if roles else None)
        if shape_type in _POLYGON_TYPES:
            counts["polygon"] += 1
            collection.features.append({"type": "Feature", "properties": properties,
                                        "geometry": _polygon_geometry(parts, lonlat, entry)})
            collection.records.append(entry)
            continue
        for k, position in enumerate(lonlat):
            point_entry = entry
            if shape_type in _MULTIPOINT_TYPES and n > 1:
                point_entry = _Record(f"{label} point {k + 1}", name, entry.role_field)
            counts["point"] += 1
            collection.features.append({"type": "Feature", "properties": dict(properties),
                                        "geometry": {"type": "Point",
                                                     "coordinates": position}})
            collection.records.append(point_entry)
    what = ", ".join(f"{count} {kind}{'s' if count != 1 else ''}"
                     for kind, count in counts.items() if count)
    collection.notes.append(f"read {layer.path}: {what or 'nothing'} ({crs_text})")
    if nulls:
        collection.notes.append(f"{layer.name}: {len(nulls)} record"
                                f"{'s' if len(nulls) > 1 else ''} without a shape not read "
                                f"(record {', '.join(map(str, nulls[:5]))}"
                                f"{', ...' if len(nulls) > 5 else ''})")


def _read_files(layer: _Layer, encoding: str | None, geometry: _Geometry | None,
                collection: _Collection) -> tuple[int, _Table, _Geometry]:
    """The layer's shape type, the NAME and ROLE values of its records and its shapes (those
    of ``geometry`` when read already), read by pyshp; damage pyshp cannot read past is a
    :class:`MapError`."""
    import shapefile as pyshp  # imported here: only shapefiles that need it pay for it

    try:
        reader = _open(pyshp, layer, encoding or "utf-8")
        try:
            table = _attributes(reader)
        except (pyshp.ShapefileException, UnicodeDecodeError):
            if encoding is not None:
                raise
            # No .cpg and not UTF-8: Windows-1252, what older ESRI tools wrote.
            collection.notes.append(f"{_file_name(layer, '.dbf')} is not UTF-8 and has no "
                                    ".cpg: its text was read as Windows-1252")
            reader = _open(pyshp, layer, "cp1252")
            table = _attributes(reader)
        if geometry is None:  # any other shapefile: pyshp's own reading, which names damage
            geometry = _Geometry.of(reader.shapes())
        return reader.shapeType, table, geometry
    except (pyshp.ShapefileException, struct.error, ValueError, IndexError, KeyError,
            TypeError, OverflowError, EOFError, UnicodeDecodeError) as err:
        # KeyError, TypeError ...: what pyshp raises on some damaged bytes (found by fuzzing).
        raise MapError(f"cannot read the shapefile ({_short(err)}); it may be damaged: "
                       "export it again", field=layer.field) from None


def _open(pyshp: Any, layer: _Layer, encoding: str) -> Any:
    return pyshp.Reader(shp=io.BytesIO(layer.files[".shp"]),
                        shx=io.BytesIO(layer.files[".shx"]),
                        dbf=io.BytesIO(layer.files[".dbf"]), encoding=encoding)


def _file_name(layer: _Layer, ext: str) -> str:
    return posixpath.splitext(layer.name)[0] + ext


def _short(err: object) -> str:
    text = str(err) or type(err).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def _encoding(layer: _Layer) -> str | None:
    """The ``.dbf``'s text encoding as its ``.cpg`` names it; ``None`` without a ``.cpg``."""
    raw = layer.files.get(".cpg")
    if raw is None:
        return None
    text = raw.decode("ascii", errors="replace").strip()
    key = text.lower()
    candidate = _CPG_NAMES.get(key) or (f"cp{key}" if key.isdigit() else key)
    try:
        return codecs.lookup(candidate).name
    except LookupError:
        raise MapError("unknown text encoding in the .cpg: write UTF-8 in it, or the encoding "
                       "the .dbf was written in", field=_file_name(layer, ".cpg"),
                       value=text) from None


def _field_names(fields: list[str], wanted: str) -> list[str]:
    """The ``.dbf`` fields named ``wanted`` in any case (``NAME``, ``Name``, ``name``)."""
    return [name for name in fields if name.upper() == wanted]


@dataclass
class _Table:
    """What is read of a ``.dbf``: its field names, and for each record the values of its
    NAME and ROLE fields (:func:`_field_names`), in the order of the fields. Only those are
    decoded: pyshp decoding every field of 10,000 records took a tenth of a second, and a
    column in another encoding than the names' must not stop the map."""

    fields: list[str]
    values: list[list[Any]]


def _attributes(reader: Any) -> _Table:
    """The table, read by pyshp."""
    fields = [f.name for f in reader.fields[1:]]
    wanted = [*_field_names(fields, "NAME"), *_field_names(fields, "ROLE")]
    if not wanted:
        return _Table(fields, [[] for _ in range(len(reader))])
    return _Table(fields, [list(record) for record in reader.iterRecords(fields=wanted)])


def _plain_table(dbf: bytes, encoding: str) -> _Table | None:
    """The table read straight from the ``.dbf``'s bytes, or ``None`` when it is not plainly
    one (a deleted or damaged record, a NAME or ROLE field that is not text, text that does
    not decode), for pyshp to read: with :func:`_plain_shapes`, a plain Polygon or Point
    layer then never imports pyshp (whose import of urllib, http and email took 0.05 s).

    dBASE III as ESRI uses it: a 32-byte header (the number of records at byte 4, the header's
    and a record's lengths at 8 and 10), 32-byte field descriptors (name, type, length) ended
    by 0x0D, then fixed-length records, each a deletion flag (a space when kept) and the
    fields. Text is decoded as pyshp does: trailing spaces and NULs dropped.
    """
    if len(dbf) < 33:
        return None
    n_records, header_length, record_length = struct.unpack_from("<IHH", dbf, 4)
    if header_length > len(dbf):
        return None
    fields: list[tuple[str, str, int, int]] = []
    at, offset = 32, 1
    while at + 32 <= header_length and dbf[at] != 0x0D:
        raw_name = dbf[at:at + 11].split(b"\0", 1)[0]
        if not raw_name.isascii():
            return None
        fields.append((raw_name.decode("ascii"), chr(dbf[at + 11]), offset, dbf[at + 16]))
        offset += dbf[at + 16]
        at += 32
    if (offset != record_length or dbf[at:at + 1] != b"\r"
            or header_length + n_records * record_length > len(dbf)):
        return None
    names = [name for name, *_ in fields]
    wanted = {*_field_names(names, "NAME"), *_field_names(names, "ROLE")}
    columns = [(start, start + size) for name, kind, start, size in fields if name in wanted]
    if any(kind != "C" for name, kind, _, _ in fields if name in wanted):
        return None
    body = dbf[header_length:header_length + n_records * record_length]
    if body[::record_length] != b" " * n_records:  # every deletion flag a space
        return None
    try:
        values = [[body[row + a:row + b].rstrip(b" \0").decode(encoding) for a, b in columns]
                  for row in range(0, len(body), record_length)]
    except UnicodeDecodeError:
        return None
    return _Table(names, values)


def _text(record: list[Any], indices: list[int]) -> str | None:
    """The first non-empty value at ``indices`` as text (numbers too: a name may be 7)."""
    for i in indices:
        value = record[i]
        if type(value) is str:  # the usual: text, stripped only when it must be
            if value and not value.isspace():
                return value if value[0] != " " and value[-1] != " " else value.strip()
            continue
        if isinstance(value, bytes):
            continue
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if value is not None and str(value).strip():
            return str(value).strip()
    return None


@dataclass
class _Geometry:
    """The shapes of one layer: each record's part starts and number of points (0: a null
    shape), and all their points' x and y in one array each."""

    parts: list[list[int]]
    counts: list[int]
    xs: np.ndarray
    ys: np.ndarray

    @property
    def nulls(self) -> list[int]:
        """The records without a shape."""
        return [i for i, n in enumerate(self.counts) if n == 0]

    @classmethod
    def of(cls, shapes: list[Any]) -> _Geometry:
        """From pyshp's shapes."""
        kept: list[list[Any]] = [[] if s.shapeType == _NULL_SHAPE else s.points
                                 for s in shapes]
        points = [p[:2] for shape_points in kept for p in shape_points]
        coords = np.array(points, dtype=np.float64).reshape(-1, 2)
        return cls([list(getattr(s, "parts", [0])) for s in shapes], list(map(len, kept)),
                   coords[:, 0].copy(), coords[:, 1].copy())


def _plain_shapes(shp: bytes, shx: bytes) -> tuple[int, _Geometry] | None:
    """The shape type and shapes of a Polygon or Point layer read straight from the bytes of
    its ``.shp`` (as the ``.shx`` places them), or ``None`` when the layer is not plainly that
    (another shape type, a null shape, any length or part that does not add up), for pyshp
    to read.

    pyshp builds a Python object per shape and a tuple per point: 0.2 s for an orchard of
    10,000 trees, a third of all the rest of planning. The format is ESRI's (the Shapefile
    Technical Description, 1998): a record is a big-endian header (number, content length in
    16-bit words), then little-endian the shape type, and for a Polygon (5) the box (4
    doubles), the numbers of parts and points, the part starts and the points (x, y
    doubles), for a Point (1) its x and y. The records are read as pyshp reads them, by the
    offsets of the ``.shx``.
    """
    if len(shp) < 100 or len(shx) < 100 or (len(shx) - 100) % 8:
        return None
    layer_type = struct.unpack_from("<i", shp, 32)[0]
    if layer_type not in (1, 5):
        return None
    index = (np.frombuffer(shx, dtype=">i4", offset=100).reshape(-1, 2).astype(np.int64) * 2)
    view = memoryview(shp)
    parts_all: list[list[int]] = []
    counts: list[int] = []
    chunks = []
    for offset, length in index.tolist():
        if length < 20 or offset < 100 or offset + 8 + length > len(shp) or struct.unpack_from(
                "<i", shp, offset + 8)[0] != layer_type:
            return None
        if layer_type == 1:
            if length != 20:
                return None
            parts_all.append([0])
            counts.append(1)
            chunks.append(view[offset + 12:offset + 28])
            continue
        if length < 52:
            return None
        n_parts, n_points = struct.unpack_from("<ii", shp, offset + 44)
        if n_parts < 1 or n_points < 1 or length != 44 + 4 * n_parts + 16 * n_points:
            return None
        parts = list(struct.unpack_from(f"<{n_parts}i", shp, offset + 52))
        if parts[0] != 0 or parts[-1] >= n_points or any(
                b <= a for a, b in itertools.pairwise(parts)):
            return None
        start = offset + 52 + 4 * n_parts
        parts_all.append(parts)
        counts.append(n_points)
        chunks.append(view[start:start + 16 * n_points])
    coords = np.frombuffer(b"".join(chunks), dtype="<f8").reshape(-1, 2)
    return layer_type, _Geometry(parts_all, counts, coords[:, 0].copy(), coords[:, 1].copy())


def _polygon_geometry(parts: list[int], lonlat: list[list[float]], entry: _Record
                      ) -> dict[str, Any]:
    """A GeoJSON Polygon or MultiPolygon from one record's rings (``parts`` starts), the
    rings grouped by orientation as ESRI writes them and each reversed for GeoJSON."""
    if len(parts) == 1:  # one ring is the exterior whatever its orientation (as pyshp has it)
        entry.rings[(0, 0)] = (0, len(lonlat))
        return {"type": "Polygon", "coordinates": [lonlat[::-1]]}
    bounds = [*parts, len(lonlat)]
    rings = [lonlat[bounds[k]:bounds[k + 1]] for k in range(len(parts))]
    for k, ring in enumerate(rings):
        if len(ring) < 3:  # pyshp's grouping cannot take it, and it is no polygon
            raise MapError(f"a ring of {len(ring)} point{'s' if len(ring) != 1 else ''}: a "
                           "polygon needs at least 3", field=f"{entry.label} part {k + 1}")
    part_of = {id(ring): k for k, ring in enumerate(rings)}
    import shapefile as pyshp  # imported here: a layer of one ring per record never needs it

    polygons = pyshp.organize_polygon_rings(rings)
    entry.multipolygon = len(polygons) > 1
    coordinates = []
    for p, polygon in enumerate(polygons):
        for r, ring in enumerate(polygon):
            # A ring pyshp rebuilt (all rings counter-clockwise) is the part of its place.
            entry.rings[(p, r)] = (part_of.get(id(ring), p if r == 0 else -1), len(ring))
        coordinates.append([ring[::-1] for ring in polygon])
    if len(coordinates) == 1:
        return {"type": "Polygon", "coordinates": coordinates[0]}
    return {"type": "MultiPolygon", "coordinates": coordinates}


# --- the coordinate system ------------------------------------------------------------------


def _lonlat_transform(layer: _Layer, xs: np.ndarray, ys: np.ndarray) -> tuple[Any, str]:
    """A function (x, y) -> (lon, lat) arrays for the layer's coordinates, from its ``.prj``,
    and the words for the notes that say which system they were in."""
    raw = layer.files.get(".prj")
    prj_name = _file_name(layer, ".prj")
    if raw is None or not raw.strip():
        _check_plain_lonlat(layer, xs, ys)
        return (lambda x, y: (x, y)), (f"no {prj_name}: the coordinates are plainly WGS 84 "
                                       "longitude/latitude and were read as such")
    text = raw.decode("utf-8", errors="replace").strip()
    if text in _WGS84_PRJ:
        return (lambda x, y: (x, y)), "WGS 84, EPSG:4326: WGS 84 longitude/latitude as they are"
    import pyproj  # imported here: only shapefiles in other systems need it

    try:
        crs = pyproj.CRS.from_user_input(text)
    except pyproj.exceptions.CRSError:
        raise MapError(f"the coordinate system in {prj_name} cannot be read (not WKT PROJ "
                       f"knows); {_PRJ_FIX}", field=prj_name, value=text) from None
    epsg = crs.to_epsg()
    described = f"{crs.name}" + (f", EPSG:{epsg}" if epsg else "")
    if epsg == 4326:
        return (lambda x, y: (x, y)), f"{described}: WGS 84 longitude/latitude as they are"
    try:
        transformer = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    except pyproj.exceptions.ProjError:
        raise MapError(f"the coordinate system {crs.name!r} in {prj_name} cannot be "
                       f"transformed to WGS 84 longitude/latitude (it is of the type "
                       f"{crs.type_name!r}); "
                       f"{_PRJ_FIX}", field=prj_name) from None

    def transform(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lon, lat = transformer.transform(x, y, errcheck=False)
        lon, lat = np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)
        bad = ~(np.isfinite(lon) & np.isfinite(lat))
        if bad.any():
            i = int(np.argmax(bad))
            raise MapError(f"a point ({_xy_text(float(x[i]), float(y[i]))}) lies outside "
                           f"where {crs.name!r} (from {prj_name}) can be transformed to WGS 84: "
                           "check that the .prj is the layer's own", field=layer.field)
        return lon, lat

    return transform, f"{described}, transformed to WGS 84 longitude/latitude"


def _check_plain_lonlat(layer: _Layer, xs: np.ndarray, ys: np.ndarray) -> None:
    """Refuse coordinates without a ``.prj`` that are not plainly longitude/latitude."""
    if not len(xs):
        return
    finite = np.isfinite(xs).all() and np.isfinite(ys).all()
    x0, x1, y0, y1 = (float(xs.min()), float(xs.max()), float(ys.min()), float(ys.max()))
    plain = (finite and max(abs(x0), abs(x1)) <= 180.0 and max(abs(y0), abs(y1)) <= 90.0
             and x1 - x0 <= NO_PRJ_MAX_SPAN_DEG and y1 - y0 <= NO_PRJ_MAX_SPAN_DEG)
    if not plain:
        raise MapError(f"{layer.title} has no .prj and its coordinates (x {_span(x0, x1)}, "
                       f"y {_span(y0, y1)}) are not plainly longitude/latitude degrees of one "
                       f"field, so their coordinate system is unknown: {_PRJ_FIX}",
                       field=layer.field)


def _span(low: float, high: float) -> str:
    return f"{_number(low)} to {_number(high)}"


def _xy_text(x: float, y: float) -> str:
    return f"x {_number(x)}, y {_number(y)}"


def _number(value: float) -> str:
    """A coordinate as the user wrote it, never with an exponent."""
    if not math.isfinite(value):
        return str(value)
    decimals = 6 if abs(value) < 1000.0 else 2  # degrees to 0.1 m; metres to the centimetre
    return f"{value:.{decimals}f}".rstrip("0").rstrip(".")


# --- GeoJSON's words in the shapefile's ----------------------------------------------------


_FEATURE_PATH = re.compile(r"features\[(\d+)\]((?:\.[A-Za-z_]+|\[\d+\])*)")
_INDICES = re.compile(r"\[(\d+)\]")


def _relabel(text: str | None, records: list[_Record]) -> str | None:
    """``text`` with every ``features[i]...`` path named as the shapefile's record."""
    if text is None:
        return None

    def name(found: re.Match[str]) -> str:
        return _record_path(records[int(found[1])], found[2])

    return _FEATURE_PATH.sub(name, text)


def _record_path(record: _Record, rest: str) -> str:
    """A GeoJSON path inside feature ``record`` (``.geometry.coordinates[0][3]``) as the
    record's part and point (counted from 1), or its attribute (``ROLE``)."""
    if rest.startswith(".properties.role") and record.role_field:
        return f"{record.label} {record.role_field}"
    if not rest.startswith(".geometry.coordinates") or not record.rings:
        return record.label
    indices = [int(i) for i in _INDICES.findall(rest)]
    if not record.multipolygon:
        indices = [0, *indices]
    if len(indices) < 2 or (indices[0], indices[1]) not in record.rings:
        return record.label
    part, length = record.rings[(indices[0], indices[1])]
    if part < 0:
        return record.label
    out = f"{record.label} part {part + 1}"
    if len(indices) >= 3 and 0 <= indices[2] < length:
        out += f" point {length - indices[2]}"  # the ring was reversed
    return out


def _in_file_terms(err: MapError, records: list[_Record]) -> MapError:
    """``err`` from reading the GeoJSON translation, naming the shapefile's records."""
    found = _FEATURE_PATH.match(err.field or "")
    reason = err.reason
    field_text = err.field
    if found:
        record = records[int(found[1])]
        field_text = _record_path(record, found[2]) + (err.field or "")[found.end():]
        if record.name:  # the label has the name: GeoJSON's "(the feature 'Pond')" repeats it
            reason = reason.removesuffix(f" (the feature {record.name!r})")
        if record.role_field:
            reason = reason.replace("properties.role", f"a {record.role_field} value")
    if field_text == "features":  # the collection as a whole: the file is the error's source
        field_text = None
    reason = _relabel(reason, records) or reason
    reason = reason.replace("a Polygon feature", "a polygon").replace(
        "a MultiPolygon feature", "a polygon").replace("a Point feature", "a point")
    return MapError(reason, field=field_text, line=err.line,
                    **({"value": err.value} if err.has_value else {}))
