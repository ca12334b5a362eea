"""``rover-nfs run vehicle:`` against a real ArduPilot Rover SITL (opt-in, as
``test_ardupilot_sitl``: set ``ARDUPILOT_SITL_BIN``, run one at a time with ``flock
/tmp/ardupilot-sitl.lock python -m pytest -p no:xdist -m ardupilot
tests/test_ardupilot_sitl_vehicle_map.py``).

A fence is written as a ground station writes it (plain pymavlink: MISSION_COUNT, each
MISSION_ITEM_INT as ArduPilot asks for it, for mission type 1); then the run takes that fence
as its map, drives around it to the goal, and leaves it on the vehicle as it was.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from sitl_fixtures import MavClient
from test_ardupilot_sitl import BINARY, _config
from test_vehicle_map import BLOCK, CIRCLE, INCLUSION

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.link import connect
from rover_nfs.mission.fence import Fence
from rover_nfs.mission.model import MissionType

pytestmark = [
    pytest.mark.ardupilot,
    pytest.mark.skipif(not BINARY, reason="set ARDUPILOT_SITL_BIN to an ArduPilot Rover SITL "
                                          "binary (ardurover) to run against real ArduPilot"),
]

GOAL_XY = (100.0, 0.0)


@pytest.mark.timeout(600)
def test_run_vehicle_drives_around_the_fence_a_ground_station_wrote_on_ardupilot(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from sitl.ardupilot import ArduPilotSitl

    config = _config(tmp_path)
    home = GeoOrigin(config.home[0], config.home[1], config.home[2])
    frame = LocalFrame(home)

    def e7(x: float, y: float) -> tuple[int, int]:
        lat, lon = frame.to_latlon(x, y)
        return round(float(lat) * 1e7), round(float(lon) * 1e7)

    rows = [(5001, float(len(INCLUSION)), xy) for xy in INCLUSION]
    rows += [(5002, float(len(BLOCK)), xy) for xy in BLOCK]
    rows.append((5004, CIRCLE[1], CIRCLE[0]))
    items = [mavlink2.MAVLink_mission_item_int_message(
        1, 1, seq, 0, command, 0, 1, param1, 0, 0, 0, *e7(*xy), 0.0, 1)
        for seq, (command, param1, xy) in enumerate(rows)]
    goal_lat, goal_lon = (float(v) for v in frame.to_latlon(*GOAL_XY))
    record = tmp_path / "record"
    with ArduPilotSitl(config) as sitl:
        client = MavClient(sitl.endpoint)
        try:
            assert client.upload(items, mission_type=1, timeout_s=30.0) == (
                mavlink2.MAV_MISSION_ACCEPTED)
        finally:
            client.close()
        with connect(sitl.endpoint, timeout_s=60.0) as link:
            before = Fence.from_mission(link.download(MissionType.FENCE))
        code = main(["run", "vehicle:", "--connect", sitl.endpoint, "--timeout", "60",
                     "--ready-timeout", "180", "--clearance", "1", "--goal-latlon",
                     f"{goal_lat:.9f},{goal_lon:.9f}", "--fence", "--fence-action", "hold",
                     "--record", str(record)])
        out = capsys.readouterr().out
        with connect(sitl.endpoint, timeout_s=60.0) as link:
            after = Fence.from_mission(link.download(MissionType.FENCE))
    assert code == ExitCode.OK, out
    assert "map: the fence on " in out and "done: goal reached" in out
    assert after == before and len(before.polygons) == 2 and len(before.circles) == 1
    rows = (record / "track.csv").read_text(encoding="utf-8").splitlines()
    assert rows[0].split(",")[3:5] == ["x_m", "y_m"] and len(rows) > 1
    track = [(float(row.split(",")[3]), float(row.split(",")[4])) for row in rows[1:]]
    assert math.dist(track[-1], GOAL_XY) <= 3.0
    # Around the block: the track never comes into it (nor into the circle).
    assert all(not (BLOCK[0][0] < x < BLOCK[1][0] and BLOCK[0][1] < y < BLOCK[2][1])
               and math.dist((x, y), CIRCLE[0]) > CIRCLE[1] for x, y in track)
