"""Map files: read and write a :class:`Map` in any of the supported formats.

This is the only module of the map formats that touches files. It picks the format, turns
operating-system and decoding failures into :class:`MapError` naming the file, and puts the
file name into every error the pure parsers raise.

Formats (names for the ``format`` arguments):

``"local-json"``
    :mod:`rover_nfs.maps.local_json`, extension ``.json``
``"geojson"``
    :mod:`rover_nfs.maps.geojson`, extension ``.geojson``
``"qgc-plan"``
    :mod:`rover_nfs.maps.qgc_plan`, extension ``.plan``
``"kml"``
    :mod:`rover_nfs.maps.kml`, extensions ``.kml`` and ``.kmz`` (read; written as ``.kml``)
``"polyfence"``
    :mod:`rover_nfs.maps.polyfence` (text, not JSON), extensions ``.waypoints`` and ``.txt``
``"shapefile"``
    :mod:`rover_nfs.maps.shapefile`, extensions ``.shp`` (its ``.shx``, ``.dbf``, ``.prj``
    and ``.cpg`` beside it) and ``.zip``; read only

When reading, the content decides first (:func:`detect_format`; a byte format such as KML by
its first bytes), the extension second; a shapefile goes by the extension or ``format`` (a
``.zip`` holding a ``.kml`` is a KMZ). A text file is a polyfence file when it is QGC WPL
text or legacy ``lat lon`` lines (:func:`~rover_nfs.maps.polyfence.is_polyfence`): the
extensions ``.waypoints`` and ``.txt`` are a mission's too, so a QGC WPL file of mission
commands read as a map is refused with the line that shows it is a mission. Files are at most
:data:`MAX_MAP_FILE_BYTES`; the JSON and polyfence formats are UTF-8 (a leading byte-order
mark is allowed), the byte formats are handed their file's bytes (KML declares its own
encoding; KMZ and a zipped shapefile are zips).

The mission file formats read and write through the same two functions,
:func:`read_text_file` and :func:`write_text_file` (a missing file, a folder, a file that
cannot be read are the same mistakes whatever the file holds), and check their arguments'
order with :func:`check_save_order`: every ``save_*`` takes the object first, then the path.
"""

from __future__ import annotations

import contextlib
import gc
import json
import os
import re
import stat
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from rover_nfs.errors import InputError, MapError
from rover_nfs.maps.geojson import dump_geojson, parse_geojson
from rover_nfs.maps.kml import dump_kml, is_kml, parse_kml
from rover_nfs.maps.local_json import dump_local_json, parse_local_json
from rover_nfs.maps.model import Map
from rover_nfs.maps.polyfence import dump_polyfence, is_polyfence, parse_polyfence
from rover_nfs.maps.qgc_plan import dump_qgc_plan_geofence, parse_qgc_plan
from rover_nfs.maps.shapefile import SIDECAR_EXTENSIONS, parse_shapefile
from rover_nfs.maps.wpl import is_wpl

__all__ = ["FORMATS", "MAX_MAP_FILE_BYTES", "check_save_order", "detect_format", "format_of_file",
           "load_map", "read_bytes_file", "read_text_file", "save_map", "write_text_file"]

MAX_MAP_FILE_BYTES = 20 * 1024 * 1024
"""Largest map file read (bytes): far above any real field, small enough to parse quickly."""

FORMATS = ("local-json", "geojson", "qgc-plan", "kml", "polyfence", "shapefile")
"""The format names :func:`load_map` and :func:`save_map` accept."""

_EXTENSIONS = {".json": "local-json", ".geojson": "geojson", ".plan": "qgc-plan",
               ".kml": "kml", ".kmz": "kml", ".waypoints": "polyfence", ".txt": "polyfence",
               ".shp": "shapefile", ".zip": "shapefile"}
#: The formats read from the file's bytes, not its text: each with its parser (bytes ->
#: Map) and the test that tells it by its first bytes.
_BYTE_FORMATS: dict[str, tuple[Callable[..., Map], Callable[[bytes], bool]]] = {
    "kml": (parse_kml, is_kml),
}
#: The formats that are text rather than JSON, read by these (text -> Map).
_TEXT_PARSERS: dict[str, Callable[..., Map]] = {"polyfence": parse_polyfence}
#: The formats written as text by their own writer, not as JSON.
_TEXT_DUMPERS: dict[str, Callable[[Map], str]] = {"kml": dump_kml, "polyfence": dump_polyfence}
#: Formats read from the bytes of a set of files: each parser takes the name of the file and
#: {name: bytes} of it and of its sidecars (:data:`_SIDECARS`).
_FILE_SET_PARSERS: dict[str, Callable[..., Map]] = {"shapefile": parse_shapefile}
#: The files beside a file of these extensions that are read with it: same stem, any case.
_SIDECARS = {".shp": SIDECAR_EXTENSIONS}
_SHAPEFILES_READ_ONLY = ("shapefiles are read, not written: save the map as .geojson (QGIS "
                         "and farm software read it) or .plan")
#: Extensions read but not written, and what to write instead.
_READ_ONLY = {".kmz": "KMZ is read, not written: save the map as .kml (Google Earth opens it)",
              ".shp": _SHAPEFILES_READ_ONLY, ".zip": _SHAPEFILES_READ_ONLY}
_PARSERS: dict[str, Callable[..., Map]] = {
    "local-json": parse_local_json,
    "geojson": parse_geojson,
    "qgc-plan": parse_qgc_plan,
}
_DUMPERS: dict[str, Callable[[Map], dict[str, Any]]] = {
    "local-json": dump_local_json,
    "geojson": dump_geojson,
    "qgc-plan": dump_qgc_plan_geofence,
}

PathLike = str | os.PathLike[str]
#: Makes the error a file wrapper raises: :class:`MapError`, or a mission file's own.
ErrorType = Callable[..., InputError]


def _accepted() -> str:
    extensions = ", ".join(f"{ext} ({name})" for ext, name in _EXTENSIONS.items())
    return f"accepted formats: {', '.join(FORMATS)}; extensions: {extensions}"


def _check_format(format: str, source: str) -> str:
    if format not in FORMATS:
        raise MapError(f"unknown map format ({_accepted()})", source=source, value=format)
    return format


def _format_from_extension(path: PathLike) -> str | None:
    return _EXTENSIONS.get(Path(path).suffix.lower())


def detect_format(data: object, path: PathLike | None = None) -> str:
    """The format name of decoded map JSON ``data``: from its content, else from ``path``.

    A JSON object with ``"fileType": "Plan"`` is a QGroundControl plan, one with
    ``"type": "FeatureCollection"`` GeoJSON, and one with a ``"frame"`` key local JSON.

    >>> detect_format({"type": "FeatureCollection", "features": []})
    'geojson'
    >>> detect_format({}, "field.plan")
    'qgc-plan'
    """
    if isinstance(data, dict):
        if data.get("fileType") == "Plan":
            return "qgc-plan"
        if data.get("type") == "FeatureCollection":
            return "geojson"
        if "frame" in data:
            return "local-json"
    by_extension = None if path is None else _format_from_extension(path)
    if by_extension in _TEXT_PARSERS:
        by_extension = None  # JSON is none of the text formats, whatever the name says
    if by_extension is None:
        raise MapError(f"cannot tell the map format from the content or the extension "
                       f"({_accepted()})", source=None if path is None else str(path))
    return by_extension


def read_text_file(path: PathLike, *, what: str = "map file", error: ErrorType = MapError,
                   max_bytes: int = MAX_MAP_FILE_BYTES) -> str:
    """The text of file ``path`` (UTF-8, a byte-order mark allowed), or ``error`` naming the
    file and what is wrong, in words that say ``what`` was expected: no such file, a folder,
    no permission, more than ``max_bytes``, not UTF-8 (with the line), or empty."""
    return _decoded(read_bytes_file(path, what=what, error=error, max_bytes=max_bytes), path,
                    what=what, error=error)


def read_bytes_file(path: PathLike, *, what: str = "map file", error: ErrorType = MapError,
                    max_bytes: int = MAX_MAP_FILE_BYTES) -> bytes:
    """The bytes of file ``path``, or ``error`` as :func:`read_text_file` words it: no such
    file, a folder, no permission, more than ``max_bytes``, or empty (nothing but blanks)."""
    source = str(path)
    try:
        info = os.stat(path)
    except ValueError:  # a NUL byte in the name: no file can be called that
        raise error("not a valid file name", source=source) from None
    except FileNotFoundError:
        raise error(f"no such file: check the path of the {what}", source=source) from None
    except PermissionError:
        raise error(f"permission denied reading the {what}", source=source) from None
    except OSError as err:
        raise error(f"cannot read the {what} ({err.strerror or err})", source=source) from None
    if stat.S_ISDIR(info.st_mode):
        raise error(f"is a folder, not a {what}: name the file itself", source=source)
    if not stat.S_ISREG(info.st_mode):
        raise error("is not a regular file", source=source)
    if info.st_size > max_bytes:
        raise error(f"{what} is {info.st_size} bytes, more than the limit of {max_bytes} bytes",
                    source=source)
    try:
        with open(path, "rb") as file:
            # One byte over the limit tells a file that grew since the stat.
            raw = file.read(max_bytes + 1)
    except PermissionError:
        raise error(f"permission denied reading the {what}", source=source) from None
    except OSError as err:
        raise error(f"cannot read the {what} ({err.strerror or err})", source=source) from None
    if len(raw) > max_bytes:
        raise error(f"{what} is more than the limit of {max_bytes} bytes", source=source)
    if not raw or raw.isspace():  # as ``not raw.strip()``, without copying the bytes
        raise error(f"{what} is empty", source=source)
    return raw


def _decoded(raw: bytes, path: PathLike, *, what: str, error: ErrorType) -> str:
    source = str(path)
    try:
        text = raw.decode("utf-8-sig")  # utf-8-sig: UTF-8, with or without a byte-order mark
    except UnicodeDecodeError as err:
        line = raw.count(b"\n", 0, err.start) + 1
        raise error(f"not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start})",
                    source=source, line=line) from None
    if not text or text.isspace():  # as ``not text.strip()``, without copying the text
        raise error(f"{what} is empty", source=source)
    return text


def _read_file_set(path: PathLike, raw: bytes) -> dict[str, bytes]:
    """{name: bytes} of file ``path`` (holding ``raw``) and of its sidecars beside it
    (:data:`_SIDECARS`: a ``.shp``'s ``.shx``, ``.dbf``, ...), each as
    :func:`read_bytes_file` reads it."""
    main = Path(path)
    files = {main.name: raw}
    wanted = _SIDECARS.get(main.suffix.lower(), ())
    stem = main.stem.lower()
    with contextlib.suppress(OSError):  # a folder that cannot be listed: no sidecars found
        for sibling in main.parent.iterdir():
            if (sibling.suffix.lower() in wanted and sibling.stem.lower() == stem
                    and sibling.is_file()):
                files[sibling.name] = read_bytes_file(sibling)
    return files


def write_text_file(path: PathLike, text: str, *, what: str = "map file",
                    error: ErrorType = MapError) -> None:
    """Write ``text`` to ``path`` as UTF-8, replacing the file; ``error`` naming the file
    when it cannot be written (a folder, no permission, no such folder)."""
    source = str(path)
    try:
        with open(path, "w", encoding="utf-8") as file:
            file.write(text)
    except IsADirectoryError:
        raise error(f"is a folder, not a {what}: name a file in it", source=source) from None
    except FileNotFoundError:
        raise error(f"cannot write the {what}: its folder does not exist (create it first)",
                    source=source) from None
    except PermissionError:
        raise error(f"permission denied writing the {what}", source=source) from None
    except OSError as err:
        raise error(f"cannot write the {what} ({err.strerror or err})", source=source
                    ) from None


def check_save_order(function: str, value: object, expected: type, path: object) -> None:
    """``TypeError`` unless ``function`` got its object (a ``expected``) first and a path
    second: ``save_waypoints(mission, path)``, as ``save_map(map, path)``.

    >>> check_save_order("save_map", "field.json", Map, Map())
    Traceback (most recent call last):
    ...
    TypeError: save_map takes the Map first, then the path: save_map(map, path)
    """
    name = expected.__name__
    call = f"{function}({name.lower()}, path)"
    if not isinstance(value, expected):
        if isinstance(path, expected):
            raise TypeError(f"{function} takes the {name} first, then the path: {call}")
        raise TypeError(f"{call}: expected a {name} first, got {type(value).__name__}")
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{call}: expected a path (str or os.PathLike) second, got "
                        f"{type(path).__name__}")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object's members as a dict; a key given twice is an error, not a silent loss."""
    out = dict(pairs)
    if len(out) == len(pairs):
        return out
    # Built in C above, looked at in Python only on the rare object that repeats a key: a
    # map of 10,000 trees has that many objects, and the loop below cost a fifth of loading.
    seen: set[str] = set()
    for key, _value in pairs:
        if key in seen:
            raise _DuplicateKey(key)
        seen.add(key)
    raise AssertionError("unreachable: a shorter dict has a repeated key")


class _DuplicateKey(Exception):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _line_of_duplicate(text: str, key: str) -> int | None:
    """The line of the second ``"key":`` in ``text`` (a good guess, for the error message)."""
    needle = json.dumps(key)
    first = text.find(needle)
    second = text.find(needle, first + len(needle)) if first >= 0 else -1
    return None if second < 0 else text.count("\n", 0, second) + 1


def _decode_json(text: str, source: str) -> Any:
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as err:
        raise MapError(f"invalid JSON: {err.msg} (column {err.colno})", source=source,
                       line=err.lineno) from None
    except _DuplicateKey as dup:
        raise MapError(f"key {dup.key!r} appears twice in one JSON object (one would be "
                       "ignored)", source=source, line=_line_of_duplicate(text, dup.key)
                       ) from None
    except RecursionError:
        raise MapError("invalid JSON: nested too deeply", source=source) from None
    except ValueError:  # an integer literal longer than Python converts (4300 digits)
        long_number = re.search(r"\d{1000,}", text)
        line = None if long_number is None else text.count("\n", 0, long_number.start()) + 1
        raise MapError("invalid JSON: a number has too many digits to read", source=source,
                       line=line) from None


def load_map(path: PathLike, *, format: str | None = None) -> Map:
    """Read the map in file ``path`` (a file only: ``rover_nfs.load_map`` also takes the
    built-in examples' ``example:NAME``).

    Parameters
    ----------
    path
        The map file.
    format
        One of :data:`FORMATS`; ``None`` picks it with :func:`detect_format`.

    Raises
    ------
    MapError
        For every failure: no such file, a folder, an unreadable file, one over
        :data:`MAX_MAP_FILE_BYTES`,
        an empty, non-UTF-8 or invalid JSON file (with line and column), an unknown format, or
        a bad map. ``source`` is always ``str(path)``.
    """
    source = str(path)
    if format is not None:
        _check_format(format, source)
    raw = read_bytes_file(path)
    byte_format = _byte_format(raw, path, format)
    if byte_format is not None:
        with cyclic_gc_paused():
            try:
                return _BYTE_FORMATS[byte_format][0](raw, source=source)
            except MapError as err:
                raise err.with_source(source) from None
    if (format or _format_from_extension(path)) in _FILE_SET_PARSERS:
        fmt = format or _format_from_extension(path)
        assert fmt is not None
        files = _read_file_set(path, raw)
        with cyclic_gc_paused():
            try:
                return _FILE_SET_PARSERS[fmt](Path(path).name, files, source=source)
            except MapError as err:
                raise err.with_source(source) from None
    text = _decoded(raw, path, what="map file", error=MapError)
    text_format = _text_format(text, format)
    if text_format is not None:
        with cyclic_gc_paused():  # a row is a few objects; a fence of trees, 100,000 rows
            return _TEXT_PARSERS[text_format](text, source=source)
    with cyclic_gc_paused():
        data = _decode_json(text, source)
        fmt = format if format is not None else detect_format(data, path)
        try:
            return _PARSERS[fmt](data, source=source)
        except MapError as err:
            raise err.with_source(source) from None


def _byte_format(raw: bytes, path: PathLike, format: str | None) -> str | None:
    """The byte format file ``path`` (holding ``raw``) is read as, or ``None`` for the JSON
    formats: the one given, else the one its first bytes tell, else its extension's."""
    name = format or next((name for name, (_, sniff) in _BYTE_FORMATS.items() if sniff(raw)),
                          None) or _format_from_extension(path)
    return name if name in _BYTE_FORMATS else None


def format_of_file(path: PathLike) -> str:
    """The format :func:`load_map` reads file ``path`` as (for a file it can read; a file
    it cannot read raises the same :class:`MapError` as :func:`load_map`)."""
    source = str(path)
    raw = read_bytes_file(path)
    byte_format = _byte_format(raw, path, None)
    if byte_format is not None:
        return byte_format
    by_extension = _format_from_extension(path)
    if by_extension in _FILE_SET_PARSERS:
        return by_extension
    text = _decoded(raw, path, what="map file", error=MapError)
    return _text_format(text, None) or detect_format(_decode_json(text, source), path)


def _text_format(text: str, format: str | None) -> str | None:
    """The text (not JSON) format ``text`` is read as, or ``None`` for the JSON formats: the
    one given, else polyfence for QGC WPL text (a mission in it is refused there, naming the
    line) or legacy ``lat lon`` lines."""
    if format is not None:
        return format if format in _TEXT_PARSERS else None
    return "polyfence" if is_wpl(text) or is_polyfence(text) else None


@contextlib.contextmanager
def cyclic_gc_paused() -> Iterator[None]:
    """The cyclic garbage collector off for a while (as it was before, after): for work that
    makes many objects that stay alive, where each collection walks them all for nothing.
    Decoding a map makes a list for every point of every obstacle (over 100,000 for an orchard
    of 10,000 trees): such a file took 0.24 s to decode with the collector, 0.15 s without.
    Reference counting frees as ever; the collector looks at whatever is left once it runs
    again."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def save_map(map: Map, path: PathLike, *, format: str | None = None) -> None:
    """Write ``map`` to file ``path`` as UTF-8 (JSON, KML or a polyfence file's text),
    replacing the file if it exists.

    Parameters
    ----------
    map
        The map to write.
    path
        The file to write.
    format
        One of :data:`FORMATS`; ``None`` picks it from the extension.

    Raises
    ------
    MapError
        For an unknown format, a map the format cannot hold (GeoJSON and .plan need
        ``map.origin``) or a file that cannot be written; ``source`` is ``str(path)``.
    TypeError
        For arguments in another order than ``(map, path)``.
    """
    check_save_order("save_map", map, Map, path)
    source = str(path)
    if Path(path).suffix.lower() in _READ_ONLY:
        raise MapError(_READ_ONLY[Path(path).suffix.lower()], source=source)
    if format is None:
        format = _format_from_extension(path)
        if format is None:
            raise MapError(f"cannot tell the map format from the extension ({_accepted()})",
                           source=source)
    _check_format(format, source)
    if format in _READ_ONLY:
        raise MapError(_READ_ONLY[format], source=source)
    try:
        if format in _TEXT_DUMPERS:
            text = _TEXT_DUMPERS[format](map)
        else:
            data = _DUMPERS[format](map)
            # allow_nan=False: a NaN written as bare NaN would not be JSON for other readers.
            text = json.dumps(data, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    except MapError as err:
        raise err.with_source(source) from None
    except ValueError as err:
        raise MapError(f"map holds a value JSON cannot represent ({err})", source=source
                       ) from None
    write_text_file(path, text)
