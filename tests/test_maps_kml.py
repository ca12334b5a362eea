"""KML and KMZ maps as Google Earth, simplekml and fastkml write them: the role rule through
KML, holes and MultiGeometry, KMZ, errors named by Placemark, the round trip, and the plain
(all at once) reading of coordinates against the checked one."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import pytest
import shapely

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps import kml as kml_module
from rover_nfs.maps.io import MAX_MAP_FILE_BYTES, load_map, save_map
from rover_nfs.maps.kml import MAX_KML_BYTES, dump_kml, is_kml, parse_kml
from rover_nfs.maps.model import Map
from rover_nfs.testing import orchard

Capsys = pytest.CaptureFixture[str]
ORIGIN = GeoOrigin(-35.3632, 149.1652, 0.0)
FRAME = LocalFrame(ORIGIN)


def lonlat(x: float, y: float) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(x, y)
    return float(lon), float(lat)


def ring(*points: tuple[float, float]) -> list[tuple[float, float]]:
    """A closed ring of (lon, lat) from local metres, as the KML libraries take it."""
    return [lonlat(x, y) for x, y in [*points, points[0]]]


def box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return ring((x0, y0), (x1, y0), (x1, y1), (x0, y1))


# A Google Earth Pro "Save Place As..." file, written by hand in its shape: a Document with
# shared styles, a Folder per layer, LookAt views, gx: extensions, a description in CDATA,
# and coordinates on tab-indented lines with an altitude of 0.
GOOGLE_EARTH_KML = """<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2" \
xmlns:kml="http://www.opengis.net/kml/2.2" xmlns:atom="http://www.w3.org/2005/Atom">
<Document>
\t<name>North paddock.kml</name>
\t<Style id="s_ylw-pushpin">
\t\t<IconStyle>
\t\t\t<scale>1.1</scale>
\t\t\t<Icon>
\t\t\t\t<href>http://maps.google.com/mapfiles/kml/pushpin/ylw-pushpin.png</href>
\t\t\t</Icon>
\t\t\t<hotSpot x="20" y="2" xunits="pixels" yunits="pixels"/>
\t\t</IconStyle>
\t\t<PolyStyle>
\t\t\t<color>7f00ff00</color>
\t\t</PolyStyle>
\t</Style>
\t<StyleMap id="m_ylw-pushpin">
\t\t<Pair>
\t\t\t<key>normal</key>
\t\t\t<styleUrl>#s_ylw-pushpin</styleUrl>
\t\t</Pair>
\t</StyleMap>
\t<Folder>
\t\t<name>North paddock</name>
\t\t<open>1</open>
\t\t<Placemark>
\t\t\t<name>Paddock</name>
\t\t\t<description><![CDATA[Fenced <b>2019</b>]]></description>
\t\t\t<LookAt>
\t\t\t\t<longitude>149.1652</longitude>
\t\t\t\t<latitude>-35.3632</latitude>
\t\t\t\t<altitude>0</altitude>
\t\t\t\t<heading>0</heading>
\t\t\t\t<tilt>0</tilt>
\t\t\t\t<range>412.5</range>
\t\t\t\t<gx:altitudeMode>relativeToSeaFloor</gx:altitudeMode>
\t\t\t</LookAt>
\t\t\t<styleUrl>#m_ylw-pushpin</styleUrl>
\t\t\t<Polygon>
\t\t\t\t<tessellate>1</tessellate>
\t\t\t\t<outerBoundaryIs>
\t\t\t\t\t<LinearRing>
\t\t\t\t\t\t<coordinates>
\t\t\t\t\t\t\t149.1640996764244,-35.36374079255394,0 149.1663003235756,-35.36374079255394,0 \
149.1663003089002,-35.36265919737971,0 149.1640996910998,-35.36265919737972,0 \
149.1640996764244,-35.36374079255394,0
\t\t\t\t\t\t</coordinates>
\t\t\t\t\t</LinearRing>
\t\t\t\t</outerBoundaryIs>
\t\t\t\t<innerBoundaryIs>
\t\t\t\t\t<LinearRing>
\t\t\t\t\t\t<coordinates>
\t\t\t\t\t\t\t149.1645398087898,-35.36338026405647,0 149.1648699043949,-35.36338026540888,0 \
149.1648699054956,-35.36310986661734,0 149.1645398109911,-35.36310986526492,0 \
149.1645398087898,-35.36338026405647,0
\t\t\t\t\t\t</coordinates>
\t\t\t\t\t</LinearRing>
\t\t\t\t</innerBoundaryIs>
\t\t\t</Polygon>
\t\t</Placemark>
\t\t<Folder>
\t\t\t<name>Trees</name>
\t\t\t<Placemark>
\t\t\t\t<name>Tree</name>
\t\t\t\t<styleUrl>#m_ylw-pushpin</styleUrl>
\t\t\t\t<Polygon>
\t\t\t\t\t<outerBoundaryIs>
\t\t\t\t\t\t<LinearRing>
\t\t\t\t\t\t\t<coordinates>
\t\t\t\t\t\t\t\t149.1654200627584,-35.36301973393458,0
\t\t\t\t\t\t\t\t149.1654640753101,-35.36301973384642,0
\t\t\t\t\t\t\t\t149.1654640751927,-35.36298368067276,0
\t\t\t\t\t\t\t\t149.1654200626606,-35.36298368076091,0
\t\t\t\t\t\t\t\t149.1654200627584,-35.36301973393458,0
\t\t\t\t\t\t\t</coordinates>
\t\t\t\t\t\t</LinearRing>
\t\t\t\t\t</outerBoundaryIs>
\t\t\t\t</Polygon>
\t\t\t</Placemark>
\t\t\t<Placemark>
\t\t\t\t<name>Tree</name>
\t\t\t\t<Polygon>
\t\t\t\t\t<outerBoundaryIs>
\t\t\t\t\t\t<LinearRing>
\t\t\t\t\t\t\t<coordinates>
\t\t\t\t\t\t\t\t149.1656401255168,-35.36301973333351,0
\t\t\t\t\t\t\t\t149.1656841380685,-35.3630197331652,0
\t\t\t\t\t\t\t\t149.1656841378532,-35.36298367999154,0
\t\t\t\t\t\t\t\t149.1656401253211,-35.36298368015985,0
\t\t\t\t\t\t\t\t149.1656401255168,-35.36301973333351,0
\t\t\t\t\t\t\t</coordinates>
\t\t\t\t\t\t</LinearRing>
\t\t\t\t\t</outerBoundaryIs>
\t\t\t\t</Polygon>
\t\t\t</Placemark>
\t\t</Folder>
\t\t<Placemark>
\t\t\t<name>Fence line</name>
\t\t\t<LineString>
\t\t\t\t<tessellate>1</tessellate>
\t\t\t\t<coordinates>
\t\t\t\t\t149.1641,-35.3637,0 149.1663,-35.3637,0
\t\t\t\t</coordinates>
\t\t\t</LineString>
\t\t</Placemark>
\t\t<Placemark>
\t\t\t<name>Home</name>
\t\t\t<LookAt>
\t\t\t\t<longitude>149.1642</longitude>
\t\t\t\t<latitude>-35.3636</latitude>
\t\t\t\t<range>100</range>
\t\t\t</LookAt>
\t\t\t<styleUrl>#m_ylw-pushpin</styleUrl>
\t\t\t<Point>
\t\t\t\t<gx:drawOrder>1</gx:drawOrder>
\t\t\t\t<coordinates>149.1642097098827,-35.36365066058186,0</coordinates>
\t\t\t</Point>
\t\t</Placemark>
\t\t<Placemark>
\t\t\t<name>Goal</name>
\t\t\t<Point>
\t\t\t\t<coordinates>149.1661902791108,-35.36274933127,0</coordinates>
\t\t\t</Point>
\t\t</Placemark>
\t</Folder>
</Document>
</kml>
"""


def write(tmp_path: Path, text: str, name: str = "field.kml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_google_earth_file_is_read_by_the_role_rule(tmp_path: Path) -> None:
    m = load_map(write(tmp_path, GOOGLE_EARTH_KML))
    assert m.name == "North paddock.kml"
    assert m.boundary is not None and m.boundary.area == pytest.approx(200 * 120, rel=1e-4)
    # The paddock's hole (a pond) is an obstacle; the trees keep their name, made unique.
    assert [o.id for o in m.obstacles] == ["Paddock hole 1", "Tree", "Tree (2)"]
    assert m.obstacle("Paddock hole 1").polygon.area == pytest.approx(30 * 30, rel=1e-3)
    assert m.start == pytest.approx((-90, -50), abs=0.01)
    assert m.goal == pytest.approx((90, 50), abs=0.01)
    assert m.start_source == "the start point, Placemark 'Home' (line 102)"
    assert m.notes == (
        "no roles in the file: 'Paddock' (the polygon containing all others) is the boundary, "
        "2 polygons are obstacles, the point 'Home' is the start, the point 'Goal' is the goal",
        "the boundary 'Paddock' has 1 hole, read as the obstacle 'Paddock hole 1'",
        "2 obstacles are named 'Tree': read as 'Tree', 'Tree (2)'",
        "not read (only Polygons and Points are): LineString of 1 Placemark "
        "(Placemark 'Fence line' (line 93))",
    )


def test_old_and_missing_namespaces_read_the_same() -> None:
    expected = parse_kml(GOOGLE_EARTH_KML.encode())
    for namespace in ('xmlns="http://earth.google.com/kml/2.1"', ""):
        text = GOOGLE_EARTH_KML.replace('xmlns="http://www.opengis.net/kml/2.2"', namespace)
        assert parse_kml(text.encode()) == expected
    # Any XML encoding: the declaration says which.
    latin = GOOGLE_EARTH_KML.replace('encoding="UTF-8"', 'encoding="ISO-8859-1"').replace(
        "North paddock.kml", "Pâturage nord")
    assert parse_kml(latin.encode("latin-1")).name == "Pâturage nord"
    utf16 = GOOGLE_EARTH_KML.replace('encoding="UTF-8"', 'encoding="UTF-16"')
    assert parse_kml(utf16.encode("utf-16")) == expected


def simplekml_field() -> Any:
    """A field as a script with simplekml draws it: folders, a MultiGeometry of hedges, a
    path, points."""
    import simplekml

    kml = simplekml.Kml(name="simplekml field")
    kml.newpolygon(name="Field", outerboundaryis=box(-100, -60, 100, 60),
                   innerboundaryis=[box(-60, -20, -30, 10), box(-20, 30, 0, 50)])
    trees = kml.newfolder(name="Trees")
    trees.newpolygon(outerboundaryis=box(20, 20, 24, 24))
    trees.newpolygon(name="Old oak", outerboundaryis=box(40, 20, 44, 24))
    hedges = kml.newmultigeometry(name="Hedges")
    hedges.newpolygon(outerboundaryis=box(60, -40, 75, -38))
    hedges.newpolygon(outerboundaryis=box(60, -30, 75, -28))
    kml.newlinestring(name="Track", coords=[lonlat(0, 0), lonlat(10, 10)])
    stops = kml.newmultigeometry(name="Stops")
    stops.newpoint(coords=[lonlat(0, -50)])
    stops.newpoint(coords=[lonlat(10, -50)])
    kml.newpoint(name="HOME", coords=[lonlat(-90, -50)])
    kml.newpoint(name="goal", coords=[lonlat(90, 50)])
    drive = kml.newgxtrack(name="Drive")  # a gx: extension: a recorded drive
    drive.newwhen(["2026-12-22T10:00:00Z", "2026-12-22T10:00:05Z"])
    drive.newgxcoord([lonlat(0, 0), lonlat(5, 5)])
    return kml


def test_simplekml_holes_multigeometry_and_folders() -> None:
    m = parse_kml(simplekml_field().kml().encode())
    assert m.boundary is not None
    assert [o.id for o in m.obstacles] == ["Field hole 1", "Field hole 2", "obstacle-1",
                                           "Old oak", "Hedges-1", "Hedges-2"]
    assert m.obstacle("Hedges-2").polygon.area == pytest.approx(15 * 2, rel=1e-3)
    assert m.start == pytest.approx((-90, -50), abs=0.01)
    assert m.goal == pytest.approx((90, 50), abs=0.01)
    # The MultiGeometry's points are read as points (named neither start nor goal), the
    # path and the track are not read, and the notes say so.
    assert "points 'Stops-1', 'Stops-2' not read (named neither start, goal nor home)" in (
        m.notes[0])
    assert m.notes[-1] == ("not read (only Polygons and Points are): LineString of 1 "
                           "Placemark (Placemark 'Track' (line 64)); gx:Track of 1 Placemark "
                           "(Placemark 'Drive' (line 93))")


def test_kmz_from_simplekml_and_from_a_zip(tmp_path: Path) -> None:
    kml = simplekml_field()
    kmz = tmp_path / "field.kmz"
    kml.savekmz(str(kmz))
    expected = parse_kml(kml.kml().encode())
    assert load_map(kmz) == expected
    # The KML need not be called doc.kml; an icon beside it is not read.
    other = tmp_path / "other.kmz"
    with zipfile.ZipFile(other, "w") as archive:
        archive.writestr("files/icon.png", b"\x89PNG\r\n")
        archive.writestr("North paddock.kml", kml.kml())
    assert load_map(other) == expected
    assert is_kml(other.read_bytes()) and not is_kml(b"PK\x03\x04 not a zip")


def fastkml_with_roles() -> str:
    """A file with explicit roles, written by fastkml with ExtendedData."""
    from fastkml import Document, Placemark, kml
    from fastkml.data import Data, ExtendedData
    from pygeoif.geometry import Point, Polygon

    def placemark(name: str, role: str, geometry: Any) -> Placemark:
        return Placemark(name=name, geometry=geometry,
                         extended_data=ExtendedData(elements=[Data(name="role", value=role)]))

    # By name the rule would read neither the gate nor the barn door: their roles make them
    # the start and goal, and the survey pin the origin.
    document = Document(name="roles", features=[
        placemark("Yard", "boundary", Polygon(box(-50, -50, 50, 50))),
        placemark("Shed", "obstacle", Polygon(box(-5, -5, 5, 5))),
        placemark("Gate", "start", Point(*lonlat(-40, 0))),
        placemark("Barn door", "goal", Point(*lonlat(40, 0))),
        placemark("Survey pin", "origin", Point(*lonlat(0, 0))),
    ])
    return kml.KML(features=[document]).to_string(prettyprint=True)


def test_fastkml_extended_data_roles_are_honoured() -> None:
    m = parse_kml(fastkml_with_roles().encode())
    assert [o.id for o in m.obstacles] == ["Shed"]
    assert m.boundary is not None and m.boundary.area == pytest.approx(100 * 100, rel=1e-4)
    assert m.start == pytest.approx((-40, 0), abs=0.01)
    assert m.goal == pytest.approx((40, 0), abs=0.01)
    assert m.origin is not None and m.origin_source is not None
    assert m.origin_source.startswith("the origin point, Placemark 'Survey pin' (line ")
    assert m.notes == ()


def test_qgis_simple_data_role_is_honoured() -> None:
    # QGIS writes a layer's attributes as SchemaData/SimpleData.
    shed = " ".join(f"{lon},{lat}" for lon, lat in box(-5, -5, 5, 5))
    text = f"""<?xml version="1.0" encoding="utf-8" ?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document id="root_doc">
<Schema name="layer" id="layer"><SimpleField name="role" type="string"></SimpleField></Schema>
<Folder><name>layer</name>
  <Placemark><name>Shed</name>
    <ExtendedData><SchemaData schemaUrl="#layer">
      <SimpleData name="role">start</SimpleData>
    </SchemaData></ExtendedData>
    <Polygon><outerBoundaryIs><LinearRing><coordinates>{shed}</coordinates></LinearRing>
    </outerBoundaryIs></Polygon>
  </Placemark>
</Folder></Document></kml>"""
    with pytest.raises(MapError) as info:
        parse_kml(text.encode())
    # The role was read (a polygon cannot be the start), and the error says it in KML terms.
    assert str(info.value) == (
        "line 5: Placemark 'Shed' ExtendedData role: a Polygon feature needs an ExtendedData "
        "role 'obstacle' or 'boundary' (got 'start')")


def test_round_trip_keeps_shapes_names_and_roles(tmp_path: Path) -> None:
    m = Map.create(orchard(3, 4, seed=1).obstacles, boundary=orchard(3, 4, seed=1).boundary,
                   start=(-5.0, -5.0), goal=(12.0, 9.0), name="Orchard & <shed>",
                   origin=GeoOrigin(-35.36320123456789, 149.16521987654321, 584.125))
    path = tmp_path / "orchard.kml"
    save_map(m, path)
    back = load_map(path)
    assert back.name == m.name
    assert [o.id for o in back.obstacles] == [o.id for o in m.obstacles]
    assert back.origin == m.origin and back.notes == ()
    assert back.start == pytest.approx(m.start, abs=1e-3)
    assert back.goal == pytest.approx(m.goal, abs=1e-3)
    assert m.boundary is not None and back.boundary is not None
    pairs = [(m.boundary, back.boundary)] + [
        (a.polygon, b.polygon) for a, b in zip(m.obstacles, back.obstacles, strict=True)]
    # Far inside 1e-7 degrees (about a centimetre): the file keeps every bit of the degrees.
    assert max(a.hausdorff_distance(b) for a, b in pairs) < 1e-5
    with pytest.raises(MapError, match=r"KMZ is read, not written: save the map as \.kml"):
        save_map(m, tmp_path / "orchard.kmz")


def test_kml_is_told_by_its_content(tmp_path: Path) -> None:
    path = write(tmp_path, GOOGLE_EARTH_KML, name="field.xml")
    assert load_map(path).boundary is not None
    assert MAX_KML_BYTES == MAX_MAP_FILE_BYTES


def bad(text: str) -> str:
    return GOOGLE_EARTH_KML.replace("149.1654640753101,-35.36301973384642,0", text)


BAD_FILES = {
    # name: (file text, the message after the file name)
    "xml": (GOOGLE_EARTH_KML.replace("<name>Goal</name>", "<name>Goal</nam>"),
            "line 116: not well-formed XML: Opening and ending tag mismatch: name line 116 "
            "and nam (column 20)"),
    "coordinate": (bad("149.16546,-35.36301x,0"),
                   "line 67: Placemark 'Tree' outer boundary: coordinate 2 is not a number "
                   "(expected lon,lat[,alt] in degrees) (got '149.16546,-35.36301x,0')"),
    "tuple": (bad("149.16546"),
              "line 67: Placemark 'Tree' outer boundary: coordinate 2 has 1 value(s): "
              "expected lon,lat or lon,lat,alt (got '149.16546')"),
    "latitude": (bad("149.16546,-135.363,0"),
                 "line 67: Placemark 'Tree' outer boundary, coordinate 2 (latitude): latitude "
                 "must be within [-90, 90] degrees (KML coordinates are lon,lat) "
                 "(got -135.363)"),
    "self-intersection": (
        bad("149.1654200626606,-35.36298368076091,0\n149.1654640751927,-35.36298368067276,0"),
        "line 65: Placemark 'Tree' outer boundary: polygon is not simple: "
        "self-intersection at lat -35.3629837, lon 149.1654641"),
    "json": ('{"type": "FeatureCollection", "features": []}\n',
             "line 1: not KML: a KML file is XML, starting with <?xml or <kml (a KMZ is a zip)"),
    "not kml": ('<?xml version="1.0"?>\n<gpx version="1.1"><trk/></gpx>\n',
                "line 2: not KML: the root element is <gpx>, not <kml>"),
    "nothing": ('<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><name>Path'
                '</name><LineString><coordinates>1,2 3,4</coordinates></LineString>'
                '</Placemark></Document></kml>',
                "no Placemark with a Polygon or Point: nothing to make a map of (not read (only "
                "Polygons and Points are): LineString of 1 Placemark (Placemark 'Path' "
                "(line 1)))"),
    "entities": ('<?xml version="1.0"?>\n<!DOCTYPE kml [<!ENTITY a "aaaaaaaaaa">'
                 + "".join(f'<!ENTITY {c} "&{p};&{p};&{p};&{p};&{p};&{p};&{p};&{p};">'
                           for p, c in zip("abcdefgh", "bcdefghi", strict=True))
                 + ']>\n<kml><Document><name>&i;</name></Document></kml>\n',
                 "line 1: a DOCTYPE in a KML file is not read (KML declares none; its "
                 "entities could expand without bound or fetch other files)"),
    "external entity": ('<?xml version="1.0"?>\n<!DOCTYPE kml [<!ENTITY secret SYSTEM '
                        '"file:///etc/passwd">]>\n<kml><Document><name>&secret;</name>'
                        '</Document></kml>\n',
                        "line 1: a DOCTYPE in a KML file is not read (KML declares none; its "
                        "entities could expand without bound or fetch other files)"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_files_are_clean_errors_naming_file_and_placemark(case: str, tmp_path: Path,
                                                              capsys: Capsys) -> None:
    text, message = BAD_FILES[case]
    path = write(tmp_path, text)
    started = time.perf_counter()
    with pytest.raises(MapError) as info:
        load_map(path)
    assert time.perf_counter() - started < 1.0  # an entity bomb is never expanded
    assert str(info.value) == f"{path}: {message}"
    assert main(["plan", str(path)]) == ExitCode.BAD_INPUT
    err = capsys.readouterr().err
    assert str(path) in err and "Traceback" not in err


def test_errors_name_the_part_and_ring() -> None:
    import simplekml

    def error(kml: Any) -> str:
        with pytest.raises(MapError) as info:
            parse_kml(kml.kml().encode())
        return str(info.value)

    bow_tie = ring((0, 0), (4, 4), (4, 0), (0, 4))
    kml = simplekml.Kml()
    kml.newpolygon(name="Field", outerboundaryis=box(-100, -60, 100, 60))
    hedges = kml.newmultigeometry(name="Hedges")
    hedges.newpolygon(outerboundaryis=box(60, -40, 75, -38))
    hedges.newpolygon(outerboundaryis=bow_tie)
    assert error(kml).startswith("line 27: Placemark 'Hedges' polygon 2 outer boundary: "
                                 "polygon is not simple: self-intersection at lat ")
    kml = simplekml.Kml()
    kml.newpolygon(name="Field", outerboundaryis=box(-100, -60, 100, 60),
                   innerboundaryis=[bow_tie])
    assert error(kml).startswith("line 14: Placemark 'Field' inner boundary 1: polygon is not "
                                 "simple: self-intersection at lat ")
    kml = simplekml.Kml()
    kml.newpolygon(name="Field", outerboundaryis=box(-100, -60, 100, 60))
    kml.newpolygon(name="Barn", outerboundaryis=box(0, 0, 20, 20),
                   innerboundaryis=[box(5, 5, 10, 10)])
    assert error(kml) == ("line 14: Placemark 'Barn': obstacle polygons with holes are not "
                          "supported (1 hole(s)); split the shape into simple polygons")
    kml = simplekml.Kml()
    kml.newpolygon(name="Field", outerboundaryis=box(-100, -60, 100, 60))
    kml.newpoint(name="Home", coords=[lonlat(0, 0)])
    kml.newpoint(name="start", coords=[lonlat(1, 0)])
    assert error(kml) == ("line 20: Placemark 'start': more than one start point (also "
                          "Placemark 'Home' (line 14)) (got 'start')")
    kml = simplekml.Kml()
    kml.newpolygon(name="Field", outerboundaryis=box(-100, -60, 100, 60))
    kml.newpoint(name="Home", coords=[lonlat(0, 0)[::-1]])
    assert error(kml).startswith(
        "line 17: Placemark 'Home' Point (latitude): latitude must be within [-90, 90] degrees "
        "(KML coordinates are lon,lat): the position ")
    assert error(kml).endswith("of the start point looks written [lat, lon], but KML "
                               "coordinates are lon,lat[,alt]: swap the two values "
                               "(got 149.1652)")


def test_kmz_without_kml_and_unnamed_placemarks_are_named(tmp_path: Path,
                                                          capsys: Capsys) -> None:
    path = tmp_path / "field.kmz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("images/overlay.png", b"\x89PNG\r\n")
    with pytest.raises(MapError) as info:
        load_map(path)
    assert str(info.value) == (f"{path}: a KMZ (zip) without a .kml file inside (it holds "
                               "images/overlay.png)")
    assert main(["plan", str(path)]) == ExitCode.BAD_INPUT
    # A zip bomb: a small KMZ whose KML would unpack past the limit is refused unread.
    bomb = tmp_path / "bomb.kmz"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("doc.kml", b"<kml>" + b" " * MAX_KML_BYTES + b"</kml>")
    assert bomb.stat().st_size < 100_000
    with pytest.raises(MapError, match=rf"the KMZ's doc.kml unpacks to {MAX_KML_BYTES + 11} "
                                       rf"bytes, more than the limit of {MAX_KML_BYTES} bytes"):
        load_map(bomb)
    # A Placemark without a name is named by its folders and its number among its siblings.
    unnamed = GOOGLE_EARTH_KML.replace("<name>Tree</name>\n\t\t\t\t<Polygon>", "<Polygon>")
    unnamed = unnamed.replace("149.1656841380685,-35.3630197331652,0", "149.1,-95.0,0")
    with pytest.raises(MapError, match=r"Folder 'North paddock' > Folder 'Trees' > "
                                       r"Placemark 2 outer boundary, coordinate 2 \(latitude\)"):
        parse_kml(unnamed.encode())
    # Two Placemarks of one name on one line (a file without line breaks) stay apart.
    trees = "".join(f"<Placemark><name>Tree</name><Polygon><outerBoundaryIs><LinearRing>"
                    f"<coordinates>{ring_text}</coordinates></LinearRing></outerBoundaryIs>"
                    f"</Polygon></Placemark>" for ring_text in (
                        " ".join(f"{lon},{lat}" for lon, lat in box(0, 0, 4, 4)),
                        " ".join(f"{lon},{lat}" for lon, lat in ring((0, 0), (4, 4), (4, 0),
                                                                      (0, 4)))))
    with pytest.raises(MapError) as info:
        parse_kml(f'<kml><Document>{trees}</Document></kml>'.encode())
    assert str(info.value).startswith("line 1: Placemark 'Tree' #2 outer boundary: polygon is "
                                      "not simple: self-intersection at lat ")


def test_plan_field_kml_end_to_end(tmp_path: Path, capsys: Capsys) -> None:
    path = write(tmp_path, GOOGLE_EARTH_KML)
    assert main(["plan", str(path), "--clearance", "1"]) == ExitCode.OK
    out = capsys.readouterr().out
    assert "note: no roles in the file: 'Paddock' (the polygon containing all others)" in out
    assert main(["plan", str(path), "--clearance", "1", "--json"]) == ExitCode.OK
    route = json.loads(capsys.readouterr().out)
    m = load_map(path)
    assert route["points"][0] == pytest.approx(list(m.start), abs=1e-6)
    assert route["points"][-1] == pytest.approx(list(m.goal), abs=1e-6)
    line = shapely.LineString(route["points"])
    assert all(line.distance(o.polygon) >= 1.0 - 1e-6 for o in m.obstacles)


def test_plain_coordinates_read_as_the_checked_ones(monkeypatch: pytest.MonkeyPatch) -> None:
    m = orchard(6, 6, seed=3)
    m = Map.create(m.obstacles, boundary=m.boundary, start=m.start, goal=m.goal,
                   origin=ORIGIN)
    text = dump_kml(m).encode()
    fast = parse_kml(text)
    assert [o.id for o in fast.obstacles] == [o.id for o in m.obstacles]
    # Every polygon's coordinates read tuple by tuple, as when one of them is not plain.
    monkeypatch.setattr(kml_module, "_plain_positions", lambda rings: None)
    assert parse_kml(text) == fast


def test_a_plan_from_another_format_does_not_import_lxml() -> None:
    probe = ("import contextlib, io, sys\n"
             "from rover_nfs.cli.main import main\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n"
             "    code = main(['plan', 'example:field', '--json'])\n"
             "print(code, 'lxml' in sys.modules)\n")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            timeout=60, check=True)
    assert result.stdout.strip() == "0 False"
