"""Fences that fit the vehicle, on the simulated rover over UDP: it refuses a fence as ArduPilot
does (a count over 84 items: NO_SPACE; more bytes than its 672: ERROR and "Fence exceeds
storage size"), the link says why, BRD_SD_FENCE gives it more, and a map's fence simplified to
fit its storage is uploaded and read back as sent; a run (in memory) fits the map's fence to
the vehicle's BRD_SD_FENCE."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from link_fixtures import flight_plan, scaled_config
from memory_vehicle import MemoryConnection, TestClock, ground_link, memory_vehicle
from sitl_fixtures import HOME_LAT_DEG, HOME_LON_DEG, start_rover  # noqa: F401

from rover_nfs.cli.exit_codes import ExitCode, exit_code_for
from rover_nfs.cli.main import main
from rover_nfs.errors import ErrorKind
from rover_nfs.link import connect
from rover_nfs.maps.io import load_map
from rover_nfs.mission import (
    Fence,
    FenceCapacity,
    FencePolygon,
    MissionType,
    VerifyError,
    first_difference,
    save_mission_file,
)
from rover_nfs.mission.fence_capacity import fence_item_count, fence_storage_bytes
from rover_nfs.mission.plan_file import Plan
from rover_nfs.protocol import MissionResult, VehicleRejectedError
from rover_nfs.run import FieldRun

SPEEDUP = 20.0


def polygons_of(sizes: list[int]) -> Fence:
    """Exclusion polygons of these sizes, a little north of home."""
    return Fence(tuple(
        FencePolygon(tuple((HOME_LAT_DEG + 1e-3 * (k + 1) + 1e-5 * math.sin(2 * math.pi * i / n),
                            HOME_LON_DEG + 1e-5 * math.cos(2 * math.pi * i / n))
                           for i in range(n)), inclusion=False)
        for k, n in enumerate(sizes)))


def udp_rover(start_rover, **params: float):  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, listen=["udpin:127.0.0.1:0"], params=params)
    return rover, rover.endpoints[0].replace("udpin:", "udpout:")


def test_a_count_over_84_items_gets_no_space(start_rover) -> None:  # noqa: F811
    rover, url = udp_rover(start_rover)
    with connect(url, timeout_s=5.0) as link, pytest.raises(VehicleRejectedError) as caught:
        link.upload(polygons_of([17] * 5).to_mission(), transfer="mission")
    assert caught.value.result is MissionResult.NO_SPACE
    assert str(caught.value) == (
        "vehicle rejected the fence upload of 85 items: MAV_MISSION_NO_SPACE (the vehicle "
        "said: Only 84 items are supported)")
    assert rover.state.fence_items == ()


def test_84_items_in_more_than_672_bytes_are_refused_once_received(start_rover) -> None:  # noqa: F811
    rover, url = udp_rover(start_rover)
    kept = polygons_of([4])
    too_big = polygons_of([21] * 4)
    assert (fence_item_count(too_big), fence_storage_bytes(too_big)) == (84, 685)
    # The link waits this long after the ERROR for an ACCEPTED that might have been overtaken.
    with connect(url, timeout_s=5.0, config=scaled_config(3.0)) as link:
        link.upload(kept.to_mission(), transfer="mission")
        with pytest.raises(VehicleRejectedError) as caught:
            link.upload(too_big.to_mission(), transfer="mission")
        assert caught.value.kind is ErrorKind.VEHICLE_REJECTED
        assert str(caught.value) == (
            "vehicle rejected the fence of 84 items once received (the vehicle said: Fence "
            "exceeds storage size): it needs more bytes than the vehicle's fence storage holds "
            "(BRD_SD_FENCE gives it more on an SD card)")
        # The fence is replaced whole or not at all: the one before stays.
        assert len(link.download(MissionType.FENCE)) == 4
    assert len(rover.state.fence_items) == 4


def test_brd_sd_fence_holds_84_items(start_rover) -> None:  # noqa: F811
    rover, url = udp_rover(start_rover, BRD_SD_FENCE=1)  # 1024 bytes, 128 items
    fence = polygons_of([21] * 4)
    with connect(url, timeout_s=5.0) as link:
        report = link.upload(fence.to_mission(), transfer="mission")
        assert report.verified
        back = link.download(MissionType.FENCE)
    assert first_difference(fence.to_mission(), back) is None
    assert len(rover.state.fence_items) == 84


def orchard_file(tmp_path: Path) -> Path:
    """A map whose fence (a 24-vertex boundary, ten trees drawn as 12-gons) needs 1179
    bytes: only simplified does it fit 672."""
    def ngon(cx: float, cy: float, r: float, n: int) -> list[list[float]]:
        return [[cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n)]
                for k in range(n)]
    path = tmp_path / "orchard.json"
    path.write_text(json.dumps({
        "frame": "local",
        "origin": {"lat_deg": HOME_LAT_DEG, "lon_deg": HOME_LON_DEG, "alt_m": 584.0},
        "boundary": ngon(0, 0, 60, 24),
        "obstacles": [{"id": f"tree-{k}", "polygon": ngon(-36 + 8 * k, 10, 0.8, 12)}
                      for k in range(10)],
        "start": [-40, -20], "goal": [40, -20]}))
    return path


def test_upload_simplifies_a_map_fence_to_fit_and_reads_it_back(start_rover, tmp_path: Path,  # noqa: F811
                                                                capsys) -> None:
    rover, url = udp_rover(start_rover)
    orchard = orchard_file(tmp_path)
    mission_file = tmp_path / "m.waypoints"
    assert main(["mission", str(orchard), "-o", str(mission_file)]) == ExitCode.OK
    capsys.readouterr()
    code = main(["upload", str(mission_file), "--connect", url, "--fence-map", str(orchard),
                 "--clearance", "2", "--transfer", "mission", "-q"])
    out = capsys.readouterr().out.splitlines()
    assert code == ExitCode.OK
    assert out[1].startswith("the fence was simplified to fit the vehicle's 672 bytes, 84 "
                             "items (ArduPilot's fence storage): it needs ")
    changes = [line for line in out if " → " in line]
    assert changes[0] == "  exclusion zone 'tree-0': 12 vertices → a circle"
    assert all(line.endswith("12 vertices → a circle") for line in changes)
    fence_line = next(line for line in out if line.startswith("fence: "))
    assert fence_line.endswith("read-back matches: upload verified")
    # As many trees as needed became circles (until it fits); the rest stayed polygons.
    stored = rover.state.fence_items
    circles = sum(1 for item in stored if item.command == 5004)
    assert circles == len(changes) < 10
    assert len(stored) == 24 + circles + 12 * (10 - circles)


def test_upload_of_a_file_fence_that_does_not_fit_is_refused_before_sending(
        start_rover, tmp_path: Path, capsys) -> None:  # noqa: F811
    rover, url = udp_rover(start_rover)
    plan_file = tmp_path / "big.plan"
    save_mission_file(Plan(flight_plan(3), polygons_of([21] * 4)), plan_file)
    code = main(["upload", str(plan_file), "--connect", url, "-q"])
    assert code == ExitCode.BAD_INPUT
    assert capsys.readouterr().err == (
        "rover-nfs upload: error: geoFence: the file's geofence does not fit the vehicle: it "
        "needs 685 bytes and 84 items, and the vehicle holds 672 bytes, 84 items (ArduPilot's "
        "fence storage); simplify it, set BRD_SD_FENCE (kB of the SD card for the fence, then "
        "reboot), or give --fence-map MAP (simplified to fit) (got 685)\n")
    assert rover.state.fence_items == () and rover.state.mission_items == ()


@pytest.mark.parametrize(("sd_fence_kb", "simplified"), [(0, True), (2, False)])
def test_run_fits_the_maps_fence_to_the_vehicles_brd_sd_fence(tmp_path: Path, sd_fence_kb: int,
                                                              simplified: bool) -> None:
    clock = TestClock()
    sim = memory_vehicle(params={"BRD_SD_FENCE": sd_fence_kb})
    link = ground_link(MemoryConnection(sim, clock))
    orchard = load_map(orchard_file(tmp_path))
    run = FieldRun(link, orchard, clearance_m=2.0, fence=True)
    run.plan()
    fence = run.run_safety.fence  # the map's, as the run will upload it
    capacity = FenceCapacity.from_params({"BRD_SD_FENCE": sd_fence_kb})
    assert capacity.fits(fence) and run.map_fence == fence
    assert bool(run.fence_notes) is simplified
    if simplified:  # ArduPilot's 672 bytes: trees became circles
        assert run.fence_notes[1] == "  exclusion zone 'tree-0': 12 vertices → a circle"
    else:  # 2 kB of SD card hold it as drawn
        assert fence_storage_bytes(fence) == 1179 and not fence.circles
    assert exit_code_for(ErrorKind.VEHICLE_REJECTED) == ExitCode.VEHICLE_REJECTED == 6


def test_by_mavftp_a_fence_too_big_is_dropped_and_auto_then_says_why(start_rover) -> None:  # noqa: F811
    # ArduPilot takes the fence.dat and keeps nothing of it (seen on SITL); the read-back
    # differs, and "auto" asks again by the mission protocol, whose refusal names the reason.
    rover, url = udp_rover(start_rover)
    too_big = polygons_of([21] * 4)
    with connect(url, timeout_s=5.0, config=scaled_config(3.0)) as link:
        with pytest.raises(VerifyError, match="item count: sent 84, read back 0"):
            link.upload(too_big.to_mission(), transfer="ftp")
        with pytest.raises(VehicleRejectedError, match="Fence exceeds storage size"):
            link.upload(too_big.to_mission())
    assert rover.state.fence_items == ()
