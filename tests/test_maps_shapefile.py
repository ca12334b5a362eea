"""Shapefile maps as QGIS and farm software export them, written here with pyshp (the format's
own library): zipped or not, in a folder or not, in WGS 84 or a projected system; the role
rule through them, and each error as the CLI shows it."""

from __future__ import annotations

import contextlib
import functools
import io
import json
import random
import re
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyproj
import pytest
import shapefile as pyshp
import shapely

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps import shapefile as shapefile_module
from rover_nfs.maps.io import load_map, save_map
from rover_nfs.maps.model import Map

#: .prj texts exactly as QGIS writes them (WKT1_ESRI).
WGS84_PRJ = ('GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,'
             '298.257223563]],PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]]')
UTM31N_PRJ = ('PROJCS["WGS_1984_UTM_Zone_31N",GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",'
              'SPHEROID["WGS_1984",6378137.0,298.257223563]],PRIMEM["Greenwich",0.0],'
              'UNIT["Degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],'
              'PARAMETER["False_Easting",500000.0],PARAMETER["False_Northing",0.0],'
              'PARAMETER["Central_Meridian",3.0],PARAMETER["Scale_Factor",0.9996],'
              'PARAMETER["Latitude_Of_Origin",0.0],UNIT["Meter",1.0]]')
#: A field near Paris, in UTM zone 31N (0°E to 6°E).
FRAME = LocalFrame(GeoOrigin(48.85, 2.35, 0.0))

Ring = list[tuple[float, float]]
Capsys = pytest.CaptureFixture[str]


def lonlat(x: float, y: float, frame: LocalFrame = FRAME) -> tuple[float, float]:
    lat, lon = frame.to_latlon(x, y)
    return float(lon), float(lat)


def clockwise(*points: tuple[float, float]) -> list[tuple[float, float]]:
    """A closed ring through local points, clockwise (as ESRI writes outer rings)."""
    ring = list(points)
    if shapely.LinearRing(ring).is_ccw:
        ring.reverse()
    return [*ring, ring[0]]


def box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return clockwise((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def hole(ring: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The same ring counter-clockwise: a hole, as ESRI writes holes."""
    return ring[::-1]


PADDOCK = box(-100, -60, 100, 60)
POND = box(-20, -10, 0, 10)
TREE_A = box(30, 20, 34, 24)
TREE_B = box(40, 20, 44, 24)


@functools.cache
def to_epsg(epsg: int) -> pyproj.Transformer:
    return pyproj.Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)


@dataclass
class Layer:
    """One shapefile to write: its shapes (local metres, turned into the layer's system),
    their NAME (and ROLE) values, and its .prj."""

    name: str
    shape_type: int
    shapes: list[object]  # rings (list of rings) for polygons, a point, or a list of points
    names: Sequence[str | None]
    roles: Sequence[str] | None = None
    prj: str | None = WGS84_PRJ
    epsg: int = 4326
    frame: LocalFrame = FRAME
    encoding: str = "utf-8"
    cpg: str | None = None
    extra: dict[str, bytes] = field(default_factory=dict)

    def to_crs(self, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        geographic = [lonlat(x, y, self.frame) for x, y in points]
        if self.epsg == 4326:
            return geographic
        lons, lats = zip(*geographic, strict=True)
        xs, ys = to_epsg(self.epsg).transform(lons, lats)
        return list(zip(np.asarray(xs).tolist(), np.asarray(ys).tolist(), strict=True))

    def files(self) -> dict[str, bytes]:
        shp, shx, dbf = io.BytesIO(), io.BytesIO(), io.BytesIO()
        writer = pyshp.Writer(shp=shp, shx=shx, dbf=dbf, shapeType=self.shape_type,
                              encoding=self.encoding)
        if self.roles is not None:  # before NAME, as a layer's fields may come in any order
            writer.field("ROLE", "C", 12)
        writer.field("NAME", "C", 40)
        for k, (shape, name) in enumerate(zip(self.shapes, self.names, strict=True)):
            if shape is None:
                writer.null()
            elif self.shape_type in (pyshp.POLYGON, pyshp.POLYGONZ):
                rings = [self.to_crs(ring) for ring in shape]  # type: ignore[attr-defined]
                if self.shape_type == pyshp.POLYGONZ:
                    writer.polyz([[(x, y, 35.0) for x, y in ring] for ring in rings])
                else:
                    writer.poly(rings)
            elif self.shape_type == pyshp.POLYLINE:
                writer.line([self.to_crs(shape)])  # type: ignore[arg-type]
            elif self.shape_type == pyshp.MULTIPOINT:
                writer.multipoint(self.to_crs(shape))  # type: ignore[arg-type]
            else:
                writer.point(*self.to_crs([shape])[0])  # type: ignore[list-item]
            writer.record(*([name] if self.roles is None else [self.roles[k], name]))
        writer.close()
        out = {f"{self.name}.shp": shp.getvalue(), f"{self.name}.shx": shx.getvalue(),
               f"{self.name}.dbf": dbf.getvalue()}
        if self.prj is not None:
            out[f"{self.name}.prj"] = self.prj.encode()
        if self.cpg is not None:
            out[f"{self.name}.cpg"] = self.cpg.encode()
        return {**out, **self.extra}


def polygons(name: str, shapes: list[list[Ring]], names: Sequence[str | None],
             **kwargs: object) -> Layer:
    return Layer(name, pyshp.POLYGON, list(shapes), names, **kwargs)  # type: ignore[arg-type]


def points(name: str, positions: list[tuple[float, float]], names: Sequence[str],
           **kwargs: object) -> Layer:
    return Layer(name, pyshp.POINT, list(positions), names, **kwargs)  # type: ignore[arg-type]


def write_zip(path: Path, *layers: Layer, folder: str = "", omit: Sequence[str] = (),
              extra: dict[str, bytes] | None = None) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for layer in layers:
            for name, data in layer.files().items():
                if name not in omit:
                    archive.writestr(folder + name, data)
        for name, data in (extra or {}).items():
            archive.writestr(name, data)
    return path


def write_folder(folder: Path, *layers: Layer, omit: Sequence[str] = ()) -> Path:
    folder.mkdir(exist_ok=True)
    for layer in layers:
        for name, data in layer.files().items():
            if name not in omit:
                (folder / name).write_bytes(data)
    return folder / f"{layers[0].name}.shp"


def field_layers(**kwargs: object) -> tuple[Layer, Layer]:
    """A paddock with a pond and two trees, and a layer with a home and a goal point."""
    return (polygons("field", [[PADDOCK], [POND], [TREE_A], [TREE_B]],
                     ["Paddock", "Pond", "Tree", "Tree"], **kwargs),
            points("points", [(-90.0, 0.0), (90.0, 0.0)], ["Home", "Goal"], **kwargs))


def same_map(a: Map, b: Map, tolerance_m: float) -> None:
    assert [o.id for o in a.obstacles] == [o.id for o in b.obstacles]
    for x, y in zip(a.obstacles, b.obstacles, strict=True):
        assert shapely.hausdorff_distance(x.polygon, y.polygon) < tolerance_m
    assert a.boundary is not None and b.boundary is not None
    assert shapely.hausdorff_distance(a.boundary, b.boundary) < tolerance_m
    assert a.start is not None and b.start is not None
    assert a.goal is not None and b.goal is not None
    assert np.allclose(a.start, b.start, atol=tolerance_m)
    assert np.allclose(a.goal, b.goal, atol=tolerance_m)


def test_a_zipped_qgis_export_in_a_folder_reads_by_the_role_rule(tmp_path: Path) -> None:
    # macOS's zip adds __MACOSX/ resource forks, which are no layers.
    path = write_zip(tmp_path / "field.zip", *field_layers(), folder="export/",
                     extra={"__MACOSX/export/._field.shp": b"\x00\x05\x16\x07junk"})
    m = load_map(path)
    assert m.boundary is not None and m.boundary.area == pytest.approx(200 * 120, rel=1e-4)
    assert [o.id for o in m.obstacles] == ["Pond", "Tree", "Tree (2)"]
    assert m.obstacles[0].polygon.area == pytest.approx(400, rel=1e-3)
    assert m.start == pytest.approx((-90, 0), abs=0.01)
    assert m.origin is not None and (m.origin.lat_deg, m.origin.lon_deg) == pytest.approx(
        (48.85, 2.35), abs=1e-7)
    # Goal: a point named goal in any case; the start's source names the record.
    assert m.goal == pytest.approx((90, 0), abs=0.01)
    assert m.start_source == "the start point, points.shp record 0 'Home'"
    assert m.name == "field"
    assert m.notes[0] == ("read export/field.shp: 4 polygons (WGS 84, EPSG:4326: WGS 84 "
                          "longitude/latitude as they are)")
    assert m.notes[2] == (
        "no roles in the file: 'Paddock' (the polygon containing all others) is the boundary, "
        "3 polygons are obstacles, the point 'Home' is the start, the point 'Goal' is the goal")


def test_a_shp_with_its_sidecars_beside_it_is_the_same_map(tmp_path: Path) -> None:
    shp = write_folder(tmp_path / "layers", *field_layers())
    zipped = load_map(write_zip(tmp_path / "field.zip", *field_layers()))
    # Named by its .shp, a layer is read alone: its points beside it are another layer.
    alone = load_map(shp, format="shapefile")
    assert alone.obstacles == zipped.obstacles and alone.boundary == zipped.boundary
    assert alone.start is None
    # A Windows zip tool's folder, written with a backslash, is a folder too.
    windows = load_map(write_zip(tmp_path / "win.zip", *field_layers(), folder="Export\\"))
    assert windows == zipped and windows.notes[0].startswith("read Export/field.shp: ")
    (tmp_path / "layers" / "field.DBF").write_bytes((tmp_path / "layers" / "field.dbf")
                                                    .read_bytes())
    (tmp_path / "layers" / "field.dbf").unlink()  # sidecars are found in any case
    assert load_map(shp).obstacles == zipped.obstacles


@pytest.mark.parametrize(("epsg", "frame"), [
    (32631, FRAME),                                           # UTM zone 31N, near Paris
    (27700, LocalFrame(GeoOrigin(51.75, -1.25, 0.0))),        # British National Grid
    (2193, LocalFrame(GeoOrigin(-43.53, 172.64, 0.0))),       # NZTM 2000, Canterbury
])
def test_a_projected_field_is_the_same_map_as_in_wgs84(tmp_path: Path, epsg: int,
                                                       frame: LocalFrame) -> None:
    prj = UTM31N_PRJ if epsg == 32631 else pyproj.CRS.from_epsg(epsg).to_wkt("WKT1_ESRI")
    geographic = load_map(write_zip(tmp_path / "wgs84.zip", *field_layers(frame=frame)))
    projected = load_map(write_zip(tmp_path / "projected.zip",
                                   *field_layers(frame=frame, prj=prj, epsg=epsg)))
    same_map(projected, geographic, tolerance_m=0.003)
    assert projected.origin is not None and geographic.origin is not None
    assert projected.origin.lat_deg == pytest.approx(geographic.origin.lat_deg, abs=1e-8)
    assert f"EPSG:{epsg}, transformed to WGS 84 longitude/latitude" in projected.notes[0]


def test_prj_texts_as_qgis_writes_them_are_proj_s_own() -> None:
    # The hand-written .prj texts above are what PROJ writes as WKT1_ESRI; the WGS 84 one the
    # reader knows without PROJ is the same, and PROJ reads it as EPSG:4326.
    assert pyproj.CRS.from_epsg(32631).to_wkt("WKT1_ESRI") == UTM31N_PRJ
    assert pyproj.CRS.from_epsg(4326).to_wkt("WKT1_ESRI") == WGS84_PRJ
    assert {pyproj.CRS.from_wkt(text).to_epsg() for text in shapefile_module._WGS84_PRJ} == {
        4326}


def test_the_direct_read_of_polygon_and_point_layers_is_pyshp_s() -> None:
    sheds = [box(60, -50, 70, -40), box(75, -50, 85, -40)]
    files = polygons("field", [[PADDOCK, hole(POND)], sheds, [TREE_A]],
                     ["Paddock", "Sheds", "Tree"]).files()
    shp, shx = files["field.shp"], files["field.shx"]
    plain = shapefile_module._plain_shapes(shp, shx)
    by_pyshp = shapefile_module._Geometry.of(
        pyshp.Reader(shp=io.BytesIO(shp), shx=io.BytesIO(shx)).shapes())
    assert plain is not None and plain[0] == pyshp.POLYGON
    direct = plain[1]
    assert direct.parts == by_pyshp.parts == [[0, 5], [0, 5], [0]]
    assert direct.counts == by_pyshp.counts
    assert np.array_equal(direct.xs, by_pyshp.xs) and np.array_equal(direct.ys, by_pyshp.ys)
    # Anything else is pyshp's to read: PolygonZ, a null shape, a record cut short.
    z = Layer("trees", pyshp.POLYGONZ, [[TREE_A]], ["Tree"]).files()
    assert shapefile_module._plain_shapes(z["trees.shp"], z["trees.shx"]) is None
    null = Layer("f", pyshp.POLYGON, [[TREE_A], None], ["Tree", ""]).files()
    assert shapefile_module._plain_shapes(null["f.shp"], null["f.shx"]) is None
    assert shapefile_module._plain_shapes(shp[:-8], shx) is None
    # Points too.
    ends = points("p", [(-90.0, 0.0), (90.0, 5.0)], ["Home", "Goal"]).files()
    plain = shapefile_module._plain_shapes(ends["p.shp"], ends["p.shx"])
    by_pyshp = shapefile_module._Geometry.of(
        pyshp.Reader(shp=io.BytesIO(ends["p.shp"]), shx=io.BytesIO(ends["p.shx"])).shapes())
    assert plain is not None and plain[0] == pyshp.POINT
    assert plain[1].counts == by_pyshp.counts == [1, 1]
    assert np.array_equal(plain[1].xs, by_pyshp.xs) and np.array_equal(plain[1].ys, by_pyshp.ys)


@pytest.mark.parametrize("layer", [
    polygons("f", [[PADDOCK], [POND], [TREE_A]], ["Paddock", "", "Étang"],
             roles=["boundary", "", "Obstacle"], encoding="cp1252", cpg="1252"),
    points("f", [(0.0, 0.0), (1.0, 1.0)], ["Home", "Tree 7"]),
])
def test_the_direct_read_of_a_dbf_is_pyshp_s(layer: Layer) -> None:
    files = layer.files()
    encoding = layer.encoding
    direct = shapefile_module._plain_table(files["f.dbf"], encoding)
    reader = pyshp.Reader(dbf=io.BytesIO(files["f.dbf"]), encoding=encoding)
    assert direct == shapefile_module._attributes(reader)
    assert direct is not None
    # The values of ROLE and NAME, in the order of the fields (ROLE is written first).
    assert direct.values[-1] == (["Obstacle", "Étang"] if layer.roles else ["Tree 7"])
    # Not plainly text in the encoding: pyshp's to read (and to say why).
    if layer.cpg:
        assert shapefile_module._plain_table(files["f.dbf"], "utf-8") is None
    deleted = bytearray(files["f.dbf"])
    deleted[deleted.index(b"\r") + 1] = ord("*")  # the first record marked deleted
    assert shapefile_module._plain_table(bytes(deleted), encoding) is None


def test_holes_several_outer_rings_polygonz_multipoint_and_skipped_layers(tmp_path: Path,
                                                                        ) -> None:
    sheds = [box(60, -50, 70, -40), box(75, -50, 85, -40)]  # one record, two outer rings
    field_ = polygons("field", [[PADDOCK, hole(POND)], sheds], ["Paddock", "Sheds"])
    trees = Layer("trees", pyshp.POLYGONZ, [[TREE_A], [TREE_B]], ["Tree", ""])  # a NULL name: blank
    ends = Layer("ends", pyshp.MULTIPOINT, [[(-90.0, 0.0)], [(90.0, 0.0), (95.0, 5.0)]],
                 ["home", "gate"])
    tracks = Layer("tracks", pyshp.POLYLINE, [[(-90.0, 0.0), (90.0, 0.0)]], ["AB line"])
    m = load_map(write_zip(tmp_path / "farm.zip", ends, field_, tracks, trees))
    assert [o.id for o in m.obstacles] == ["Paddock hole 1", "Sheds-1", "Sheds-2", "Tree",
                                           "obstacle-3"]
    assert m.obstacles[0].polygon.area == pytest.approx(400, rel=1e-3)
    assert m.obstacles[1].polygon.area == pytest.approx(100, rel=1e-3)
    assert m.boundary is not None and len(m.boundary.interiors) == 0
    assert m.start == pytest.approx((-90, 0), abs=0.01) and m.goal is None
    notes = "\n".join(m.notes)
    assert "read ends.shp: 3 points" in notes
    assert "tracks.shp not read: its records are PolyLines (only polygons and points" in notes
    # A MultiPoint record is one point per member, each read by the rule.
    assert "points 'gate', 'gate' not read (named neither start, goal nor home)" in notes


def test_records_without_a_shape_are_skipped_and_said(tmp_path: Path) -> None:
    layer = Layer("field", pyshp.POLYGON, [[PADDOCK], None, [POND]], ["Paddock", "Gone", "Pond"])
    m = load_map(write_zip(tmp_path / "f.zip", layer))
    assert [o.id for o in m.obstacles] == ["Pond"]
    assert "field.shp: 1 record without a shape not read (record 1)" in m.notes


def test_roles_from_a_role_field_in_any_case(tmp_path: Path) -> None:
    # Points named neither start nor goal, with the ROLE field saying what they are.
    layer = polygons("field", [[PADDOCK], [POND]], ["North", "Pond"],
                     roles=["Boundary", "OBSTACLE"])
    ends = points("ends", [(-90.0, 0.0), (90.0, 0.0)], ["a", "b"], roles=["start", "Goal"])
    m = load_map(write_zip(tmp_path / "f.zip", layer, ends))
    assert m.boundary is not None and [o.id for o in m.obstacles] == ["Pond"]
    assert m.start == pytest.approx((-90, 0), abs=0.01)
    assert m.goal == pytest.approx((90, 0), abs=0.01)
    assert not any("role" in note for note in m.notes)


def test_cpg_decides_the_text_encoding(tmp_path: Path) -> None:
    etang = polygons("field", [[PADDOCK], [POND]], ["Paddock", "Étang"], encoding="cp1252",
                     cpg="1252")
    assert [o.id for o in load_map(write_zip(tmp_path / "a.zip", etang)).obstacles] == [
        "Étang"]
    # No .cpg: UTF-8, else Windows-1252, said in the notes.
    etang.cpg = None
    m = load_map(write_zip(tmp_path / "b.zip", etang))
    assert [o.id for o in m.obstacles] == ["Étang"]
    assert "field.dbf is not UTF-8 and has no .cpg: its text was read as Windows-1252" in m.notes
    utf8 = polygons("field", [[PADDOCK], [POND]], ["Paddock", "Étang"], cpg="UTF-8")
    assert [o.id for o in load_map(write_zip(tmp_path / "c.zip", utf8)).obstacles] == ["Étang"]


def test_without_a_prj_plain_lonlat_is_read_and_said(tmp_path: Path) -> None:
    m = load_map(write_zip(tmp_path / "f.zip", *field_layers(prj=None)))
    assert [o.id for o in m.obstacles] == ["Pond", "Tree", "Tree (2)"]
    assert ("read field.shp: 4 polygons (no field.prj: the coordinates are plainly WGS 84 "
            "longitude/latitude and were read as such)") in m.notes


def test_writing_a_shapefile_says_what_to_write_instead(tmp_path: Path) -> None:
    m = load_map(write_zip(tmp_path / "f.zip", *field_layers()))
    with pytest.raises(MapError, match=r"shapefiles are read, not written: save the map as "
                                       r"\.geojson"):
        save_map(m, tmp_path / "x.shp")


def bowtie_layer(**kwargs: object) -> Layer:
    crossing = [(20.0, 20.0), (30.0, 30.0), (30.0, 20.0), (20.0, 30.0), (20.0, 20.0)]
    return polygons("field", [[PADDOCK], [POND], [crossing]], ["Paddock", "Pond", "Bow tie"],
                    **kwargs)


def corrupt(path: Path) -> Path:
    """A zip whose .shp is cut short, as a failed download leaves it."""
    layer = polygons("field", [[PADDOCK], [POND]], ["Paddock", "Pond"])
    files = layer.files()
    files["field.shp"] = files["field.shp"][:150]
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in files.items():
            archive.writestr(name, data)
    return path


LOCAL_PRJ = 'LOCAL_CS["Site grid",UNIT["Meter",1.0]]'
ERRORS = {
    "no .shx in the zip": (
        lambda d: write_zip(d / "field.zip", *field_layers(), folder="export/",
                            omit=["field.shx"]),
        "field.zip: export/field.shp: field.shp has no field.shx (the shape index) in the "
        "zip: a shapefile is the .shp with its .shx and .dbf (and .prj); zip them together"),
    "no .dbf beside the .shp": (
        lambda d: write_folder(d / "layers", *field_layers(), omit=["field.dbf"]),
        "field.shp: the .shp has no field.dbf (the attribute table) beside it"),
    "a zip without a .shp": (
        lambda d: write_zip(d / "field.zip", extra={"field.gpx": b"<gpx/>"}),
        "field.zip: the zip holds no shapefile (.shp): it holds field.gpx"),
    "a corrupt .shp": (
        lambda d: corrupt(d / "field.zip"),
        "field.zip: field.shp: cannot read the shapefile (Declared file size"),
    "an unknown coordinate system": (
        lambda d: write_zip(d / "field.zip", *field_layers(prj=LOCAL_PRJ)),
        "field.zip: field.prj: the coordinate system 'Site grid' in field.prj cannot be "
        "transformed to WGS 84 longitude/latitude"),
    "a .prj that is not WKT": (
        lambda d: write_zip(d / "field.zip", *field_layers(prj="PROJCS[nonsense")),
        "field.zip: field.prj: the coordinate system in field.prj cannot be read"),
    "a self-intersecting record": (
        lambda d: write_zip(d / "field.zip", bowtie_layer()),
        "field.zip: field.shp record 2 'Bow tie' part 1: polygon is not simple: "
        "self-intersection at lat 48.8502"),
    "UTM coordinates without a .prj": (
        lambda d: write_zip(d / "field.zip", *field_layers(prj=None, epsg=32631)),
        "field.zip: field.shp: field.shp has no .prj and its coordinates (x 452214.42 to "
        "452415.36, y 5410924.06 to 5411045.72) are not plainly longitude/latitude degrees "
        "of one field"),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_each_error_is_a_clean_exit_3_naming_the_file(tmp_path: Path, capsys: Capsys,
                                                      case: str) -> None:
    make, expected = ERRORS[case]
    path = make(tmp_path)
    code = main(["plan", str(path), "--start", "-90,0", "--goal", "90,0"])
    err = capsys.readouterr().err
    assert code == ExitCode.BAD_INPUT, err
    assert "Traceback" not in err
    assert expected in err
    assert re.search(r"\d[eE][-+]?\d", err) is None  # no exponents


def test_a_bad_point_is_named_by_record_part_and_point(tmp_path: Path) -> None:
    # A vertex 150 km out (a typo in one coordinate): the record, its part and the point.
    far = [(-20.0, -10.0), (0.0, -10.0), (0.0, 150_000.0), (-20.0, 10.0), (-20.0, -10.0)]
    ring = far if not shapely.LinearRing(far).is_ccw else far[::-1]
    with pytest.raises(MapError) as info:
        load_map(write_zip(tmp_path / "f.zip", polygons("field", [[PADDOCK], [ring]],
                                                        ["Paddock", "Pond"],
                                                        roles=["boundary", "obstacle"])))
    assert ring[2] == (0.0, 150_000.0)
    assert info.value.field == "field.shp record 1 'Pond' part 1 point 3"
    assert "km from the map origin" in info.value.reason
    assert "(the feature" not in info.value.reason  # the record's name is in the field


def test_plan_field_zip_end_to_end(tmp_path: Path, capsys: Capsys) -> None:
    path = write_zip(tmp_path / "field.zip", *field_layers(prj=UTM31N_PRJ, epsg=32631),
                     folder="field/")
    assert main(["plan", str(path), "--json", "--clearance", "1"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    route = shapely.LineString([p[:2] for p in out["points"]])
    m = load_map(path)
    assert route.coords[0] == pytest.approx(m.start, abs=1e-6)
    assert route.coords[-1] == pytest.approx(m.goal, abs=1e-6)
    for obstacle in m.obstacles:
        assert route.distance(obstacle.polygon) >= 1.0 - 1e-6
    assert out["length_m"] > 180.0  # around the pond, not through it
    assert main(["plan", str(path)]) == ExitCode.OK
    text = capsys.readouterr().out
    assert "note: read field/field.shp: 4 polygons (WGS 84 / UTM zone 31N, EPSG:32631" in text


def damaged(data: bytes, rng: random.Random) -> bytes:
    """``data`` with a few bytes changed, or cut short, as a bad copy leaves a file."""
    out = bytearray(data)
    for _ in range(rng.randint(1, 6)):
        out[rng.randrange(len(out))] = rng.randrange(256)
    return bytes(out[:rng.randrange(len(out))] if rng.random() < 0.3 else out)


def test_damaged_files_and_zips_are_map_errors_never_anything_else(tmp_path: Path) -> None:
    # Seeded: the exceptions pyshp and zipfile raise on damaged bytes (KeyError, zlib.error,
    # NotImplementedError, ...) all become MapErrors; some damage is harmless and reads.
    rng = random.Random(0)
    layers = field_layers()
    files = {**layers[0].files(), **layers[1].files()}
    targets = [name for name in files if name.endswith((".shp", ".shx", ".dbf"))]
    for _ in range(150):
        name = rng.choice(targets)
        with contextlib.suppress(MapError):
            shapefile_module.parse_shapefile("field.shp", {**files, name: damaged(files[name],
                                                                                  rng)})
    zipped = write_zip(tmp_path / "f.zip", *layers, folder="x/").read_bytes()
    for _ in range(150):
        with contextlib.suppress(MapError):
            shapefile_module.parse_shapefile("f.zip", {"f.zip": damaged(zipped, rng)})
