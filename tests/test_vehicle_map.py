"""MAP ``vehicle:``: the fence the vehicle holds as the map, end to end on the simulated rover in
memory on a test clock (each command's link is a new one over the same vehicle).

The fence is written as a ground station writes it: a plain pymavlink MISSION_COUNT /
MISSION_REQUEST_INT / MISSION_ITEM_INT exchange (no rover-nfs code on that side). It holds an
inclusion rectangle around home, an exclusion block across the straight line from home to the
goal, and an exclusion circle beside it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from memory_vehicle import DroppingMemoryConnection, MemoryConnection, TestClock, ground_link
from memory_vehicle import memory_vehicle as make_vehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from shapely.geometry import LineString, Point

from rover_nfs.cli import transfer_common
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.model import Circle, Map, Obstacle
from rover_nfs.mission.fence import Fence
from rover_nfs.mission.model import MissionType
from rover_nfs.run.vehicle_map import VEHICLE_MAP, fence_map, read_vehicle_map

HOME = (-35.363262, 149.165237, 584.0)
FRAME = LocalFrame(GeoOrigin(*HOME))
#: The zones in metres from home: (inclusion, vertices) polygons and (centre, radius) circles.
INCLUSION = [(-10.0, -30.0), (110.0, -30.0), (110.0, 30.0), (-10.0, 30.0)]
BLOCK = [(40.0, -12.0), (55.0, -12.0), (55.0, 12.0), (40.0, 12.0)]
CIRCLE = ((80.0, 8.0), 5.0)
GOAL_XY = (100.0, 0.0)
CLEARANCE_M = 1.0


def latlon(x: float, y: float) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(x, y)
    return float(lat), float(lon)


GOAL = latlon(*GOAL_XY)
GOAL_ARG = f"{GOAL[0]:.9f},{GOAL[1]:.9f}"


def fence_items() -> list[Any]:
    """The fence as MISSION_ITEM_INTs, frame 0 (global), as QGroundControl sends them."""
    rows: list[tuple[int, float, tuple[float, float]]] = []
    for command, ring in ((5001, INCLUSION), (5002, BLOCK)):
        rows += [(command, float(len(ring)), latlon(*xy)) for xy in ring]
    center, radius_m = CIRCLE
    rows.append((5004, radius_m, latlon(*center)))
    return [mavlink2.MAVLink_mission_item_int_message(
        1, 1, seq, 0, command, 0, 1, param1, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0.0,
        1) for seq, (command, param1, (lat, lon)) in enumerate(rows)]


def gcs_upload(connection: MemoryConnection, items: list[Any], mission_type: int) -> int:
    """A ground station's upload: MISSION_COUNT, each item as the vehicle asks for it; the
    final MISSION_ACK's type."""
    clock = connection.clock
    connection.send(mavlink2.MAVLink_mission_count_message(1, 1, len(items), mission_type))
    deadline_s = clock.now_s + 30.0
    while clock.now_s < deadline_s:
        message = connection.receive(clock.now_s + 1.0)
        if message is None or getattr(message, "mission_type", None) != mission_type:
            continue
        if message.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            connection.send(items[message.seq])
        elif message.get_type() == "MISSION_ACK":
            return int(message.type)
    raise AssertionError("no MISSION_ACK")


def on_vehicle(connection: MemoryConnection) -> Fence:
    """The fence the vehicle holds now, as rover-nfs reads it."""
    return Fence.from_mission(ground_link(connection).download(MissionType.FENCE))


def _rover(monkeypatch: pytest.MonkeyPatch, *, with_mission: bool) -> DroppingMemoryConnection:
    """The simulated rover at home, with the fence written by a ground station (and a
    mission, ``with_mission``); every command reaches it in memory."""
    # Its collision monitor watches the real zones: a track into one is a collision.
    zones = Map.create([BLOCK, Obstacle.of_circle("circle", Circle(*CIRCLE), sides=64)],
                       origin=GeoOrigin(*HOME))
    vehicle = make_vehicle(home=HOME, ekf_delay_s=3.0, params={"WP_RADIUS": 1.0},
                           field_map=zones)
    connection = DroppingMemoryConnection(vehicle, TestClock())
    ground_link(connection)  # booted: its heartbeat heard
    assert gcs_upload(connection, fence_items(), 1) == mavlink2.MAV_MISSION_ACCEPTED
    if with_mission:  # as a ground station leaves one: seq 0 home, then a waypoint
        waypoints = [mavlink2.MAVLink_mission_item_int_message(
            1, 1, seq, 0, 16, 0, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0.0, 0)
            for seq, (lat, lon) in enumerate([HOME[:2], latlon(-5.0, 20.0)])]
        assert gcs_upload(connection, waypoints, 0) == mavlink2.MAV_MISSION_ACCEPTED

    # Every command's link opens as it does on a socket (open_link, its announcement and its
    # checks), to this vehicle.
    monkeypatch.setattr(transfer_common, "connect",
                        lambda url, **_: ground_link(connection, timeout_s=20.0))
    return connection


@pytest.fixture
def rover(monkeypatch: pytest.MonkeyPatch) -> DroppingMemoryConnection:
    """The rover with the fence and a mission."""
    return _rover(monkeypatch, with_mission=True)


def plan_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, Any]:
    code = main(["plan", *args, "--goal-latlon", GOAL_ARG, "--clearance", str(CLEARANCE_M),
                 "--json"])
    captured = capsys.readouterr()
    assert code == ExitCode.OK, captured.err
    result: dict[str, Any] = json.loads(captured.out)  # the whole of stdout: JSON alone
    if VEHICLE_MAP in args:
        assert "vehicle: " in captured.err  # which vehicle answered: on stderr
    return result


def clearance_to_zones_m(points: list[list[float]]) -> float:
    path = LineString(points)
    return min(path.distance(LineString([*BLOCK, BLOCK[0]]).convex_hull),
               path.distance(Point(CIRCLE[0]).buffer(CIRCLE[1], 256)))


def test_plan_vehicle_plans_around_the_fence_a_ground_station_wrote(
        rover: MemoryConnection, capsys: pytest.CaptureFixture[str]) -> None:
    out = plan_json(capsys, VEHICLE_MAP, "--connect", "memory:vehicle")
    assert out["origin"]["source"] == "the vehicle's home (HOME_POSITION)"
    assert out["origin"]["lat_deg"] == pytest.approx(HOME[0], abs=1e-7)
    assert out["start"]["source"] == "the vehicle's home"
    assert out["points"][0] == [0.0, 0.0]
    assert out["points"][-1] == pytest.approx(list(GOAL_XY), abs=1e-3)
    assert len(out["points"]) > 2  # around the block, not through it
    # The zones travelled on the 1e-7 degree grid (about a centimetre) from these metres.
    assert clearance_to_zones_m(out["points"]) >= CLEARANCE_M - 0.02
    assert any(note.startswith("the map is the fence on memory:vehicle, 3 zones, downloaded ")
               for note in out["notes"])
    text = main(["plan", VEHICLE_MAP, "--connect", "memory:vehicle", "--goal-latlon", GOAL_ARG])
    said = capsys.readouterr()
    assert text == ExitCode.OK
    assert "note: the map is the fence on memory:vehicle, 3 zones" in said.out
    assert "note: its zones are read as drawn" in said.out


def test_the_fence_s_circle_stays_a_circle(rover: MemoryConnection) -> None:
    held = read_vehicle_map(ground_link(rover))
    circles = [o for o in held.map.obstacles if o.circle is not None]
    assert [o.id for o in circles] == ["exclusion-circle-1"]
    circle = circles[0].circle
    assert circle is not None and circle.radius_m == CIRCLE[1]
    assert math.dist(circle.center, CIRCLE[0]) < 0.02  # the 1e-7 degree grid: about a cm
    assert [o.id for o in held.map.obstacles if o.circle is None] == ["exclusion-polygon-1"]
    assert held.map.boundary is not None and held.map.boundary.area == pytest.approx(
        120 * 60, rel=1e-3)
    assert not held.inclusion_union  # the simulated rover has no FENCE_OPTIONS: unset


def test_run_vehicle_drives_around_the_fence_to_the_goal_and_leaves_it_as_it_was(
        rover: DroppingMemoryConnection, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    before = on_vehicle(rover)
    run = ["run", VEHICLE_MAP, "--connect", "memory:vehicle", "--goal-latlon", GOAL_ARG,
           "--clearance", str(CLEARANCE_M), "--fence", "--quiet"]
    # The checks of a run hold as for any map: RTL's straight line home from behind the block
    # goes through it.
    assert main([*run, "--record", str(tmp_path / "refused")]) == (
        ExitCode.UNSAFE_VEHICLE_SETTINGS)
    assert "goes through obstacle 'exclusion-polygon-1'" in capsys.readouterr().err
    code = main([*run, "--fence-action", "hold", "--record", str(tmp_path / "rec")])
    out, err = capsys.readouterr()
    assert code == ExitCode.OK, out + err
    assert "map: the fence on memory:vehicle (vehicle:), its home the origin" in out
    assert "the vehicle's fence, which is the map, stays and is enabled (--fence)" in out
    assert "done: goal reached" in out
    pose = rover.vehicle.unicycle.pose
    assert math.dist((pose.x_east_m, pose.y_north_m), GOAL_XY) <= 1.0 + 0.5
    assert rover.vehicle.events.fence_breaches == [] and rover.vehicle.events.collisions == []
    summary = json.loads((tmp_path / "rec" / "summary.json").read_text(encoding="utf-8"))
    assert [u["type"] for u in summary["uploads"]] == ["mission"]  # no fence uploaded
    assert on_vehicle(rover) == before


@pytest.mark.parametrize("with_mission", [True, False])
def test_download_fence_geojson_then_plan_gives_the_vehicle_s_route(
        with_mission: bool, monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    # Without a mission there is no home at its seq 0: the file gets the vehicle's.
    _rover(monkeypatch, with_mission=with_mission)
    onboard = plan_json(capsys, VEHICLE_MAP, "--connect", "memory:vehicle")
    for name in ("f.geojson", "f.plan"):
        path = tmp_path / name
        assert main(["download", "--connect", "memory:vehicle", "--fence", "-o", str(path),
                     "-q"]) == ExitCode.OK
        capsys.readouterr()
        from_file = plan_json(capsys, str(path))
        assert len(from_file["points_latlon"]) == len(onboard["points_latlon"]), name
        for got, want in zip(from_file["points_latlon"], onboard["points_latlon"], strict=True):
            assert got == pytest.approx(want, abs=1e-7), name  # about a centimetre


def test_mission_vehicle_then_upload_keeping_the_vehicle_s_fence(
        rover: MemoryConnection, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = on_vehicle(rover)
    path = tmp_path / "m.plan"
    assert main(["mission", VEHICLE_MAP, "--connect", "memory:vehicle", "--goal-latlon",
                 GOAL_ARG, "--fence", "-o", str(path)]) == ExitCode.OK
    assert "note: the map is the fence on memory:vehicle, 3 zones" in capsys.readouterr().out
    written = json.loads(path.read_text(encoding="utf-8"))["geoFence"]
    # Its zones grown by the clearance (less 2 cm, and 2 cm more for rounding): marked.
    assert written["roverNfsClearance_m"] == pytest.approx(0.96)
    code = main(["upload", str(path), "--connect", "memory:vehicle", "--fence-map",
                 VEHICLE_MAP, "-q"])
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert "fence: the vehicle's own (vehicle:), kept as it is" in out
    assert [line.split(":")[0] for line in out.splitlines() if "uploaded" in line] == [
        "mission"]
    assert on_vehicle(rover) == before


def test_a_vehicle_without_a_fence_is_a_clear_error(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    connection = MemoryConnection(make_vehicle(home=HOME), TestClock())
    monkeypatch.setattr(transfer_common, "connect", lambda url, **_: ground_link(connection))
    code = main(["plan", VEHICLE_MAP, "--connect", "memory:vehicle", "--goal", "10,0"])
    err = capsys.readouterr().err
    assert code == ExitCode.BAD_INPUT
    assert "memory:vehicle holds no fence (no inclusion or exclusion zone)" in err
    assert "rover-nfs upload MISSION --connect URL --fence-map MAP" in err
    assert "Traceback" not in err


def test_a_download_that_fails_is_a_link_error(
        rover: DroppingMemoryConnection, capsys: pytest.CaptureFixture[str]) -> None:
    rover.drop_types = {"MISSION_COUNT"}
    code = main(["plan", VEHICLE_MAP, "--connect", "memory:vehicle", "--transfer", "mission",
                 "--goal", "10,0"])
    err = capsys.readouterr().err
    assert code == ExitCode.LINK_ERROR, err
    assert "Traceback" not in err


def test_vehicle_needs_connect_and_connect_needs_vehicle(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", VEHICLE_MAP, "--goal", "1,1"]) == ExitCode.USAGE
    assert "give its link with --connect URL" in capsys.readouterr().err
    assert main(["mission", "example:paper", "--connect", "udp:0.0.0.0:14550", "-o",
                 "x.waypoints"]) == ExitCode.USAGE
    assert "argument --connect: only with MAP vehicle:" in capsys.readouterr().err


def test_fence_map_is_pure_and_says_what_it_left_out() -> None:
    fence = Fence.from_mission(_mission(fence_items()))
    map_ = fence_map(fence, home=HOME, where="udp:x", downloaded="now")
    assert map_.origin == GeoOrigin(*HOME) and map_.start == (0.0, 0.0)
    assert map_.notes[0] == "the map is the fence on udp:x, 3 zones, downloaded now"
    no_home = fence_map(fence, where="udp:x")
    assert no_home.start is None and "reported no home" in no_home.notes[-1]


def _mission(items: list[Any]) -> Any:
    from rover_nfs.mission.model import Mission, MissionItem

    return Mission(tuple(MissionItem(command=i.command, frame=6, param1=i.param1,
                                     lat_deg=i.x / 1e7, lon_deg=i.y / 1e7) for i in items),
                   MissionType.FENCE)


def test_a_fence_changed_after_it_was_read_is_refused(rover: DroppingMemoryConnection) -> None:
    from rover_nfs.errors import MapError
    from rover_nfs.run import FieldRun

    link = ground_link(rover, timeout_s=20.0)
    held = read_vehicle_map(link)
    # Another ground station writes a fence of its own: the inclusion rectangle alone.
    assert gcs_upload(rover, fence_items()[:len(INCLUSION)], 1) == (
        mavlink2.MAV_MISSION_ACCEPTED)
    with FieldRun(link, held.map, clearance_m=CLEARANCE_M, vehicle_fence=held.fence) as run, \
            pytest.raises(MapError, match="the vehicle's fence changed after it was read as "
                                          "the map") as refused:
        run.plan(goal=GOAL_XY)
    assert "it now holds 1 zone, the map was read from 3 zones" in str(refused.value)


@pytest.mark.parametrize("union", [False, True])
def test_several_inclusion_zones_are_kept_as_the_vehicle_keeps_them(union: bool) -> None:
    from rover_nfs.mission.fence import FenceCircle

    fence = Fence.from_mission(_mission(fence_items()))
    two = Fence(fence.polygons, (FenceCircle(latlon(0.0, 0.0), 50.0, inclusion=True),))
    map_ = fence_map(two, home=HOME, inclusion_union=union, where="udp:x")
    rectangle_m2 = 120.0 * 60.0
    assert map_.boundary is not None
    # Inside all of them (FENCE_OPTIONS bit 1 unset): their intersection; inside any one of
    # them (set): their union.
    if union:
        assert map_.boundary.area > rectangle_m2
    else:
        assert map_.boundary.area < rectangle_m2
