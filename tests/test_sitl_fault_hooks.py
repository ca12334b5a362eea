"""Faults a ground station's run must survive: messages the link always loses on the way down
(``FaultConfig.drop_types``) and a stalled rover (``set_wheels_blocked``)."""

from __future__ import annotations

import math
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import connect, offset_deg, start_rover, waypoint  # noqa: F401

from sitl import FaultConfig
from sitl.cli import build_parser, config_from_args
from sitl.mission_server import Peer
from sitl.vehicle import AUTO, Vehicle, VehicleConfig

GCS = Peer(link=1, sysid=255, compid=190)


def square_items() -> list[object]:
    points = [(0.0, 0.0), (12.0, 0.0), (12.0, 12.0), (0.0, 12.0)]
    return [waypoint(seq, *offset_deg(n, e)) for seq, (n, e) in enumerate(points)]


# -- drop_types -----------------------------------------------------------------------------

def test_drop_types_are_checked_names() -> None:
    config = FaultConfig(drop_types=frozenset({"MISSION_ITEM_REACHED", "STATUSTEXT"}))
    assert config.drop_types == {"MISSION_ITEM_REACHED", "STATUSTEXT"} and not config.is_perfect
    assert FaultConfig(drop_types="MISSION_CURRENT, STATUSTEXT").drop_types == {  # type: ignore[arg-type]
        "MISSION_CURRENT", "STATUSTEXT"}
    with pytest.raises(ValueError, match=r"drop_types: 'MISSION_ITEM_REACHD' is not a MAVLink "
                                         r"message type; did you mean MISSION_ITEM_REACHED"):
        FaultConfig(drop_types=frozenset({"MISSION_ITEM_REACHD"}))


def test_drop_types_option_reaches_the_config() -> None:
    args = build_parser().parse_args([
        "--listen", "tcp:127.0.0.1:0", "--drop-types", "mission_item_reached,STATUSTEXT",
        "--drop-types", "MISSION_CURRENT"])
    assert config_from_args(args).faults.drop_types == {
        "MISSION_ITEM_REACHED", "STATUSTEXT", "MISSION_CURRENT"}


def test_dropped_types_never_reach_the_ground_but_happen(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=100.0, faults=FaultConfig(  # the drive, sooner over
        drop_types=frozenset({"MISSION_ITEM_REACHED", "STATUSTEXT"})))
    gcs = connect(rover)
    rover.wait_for(lambda s: s.ekf_ready, 5.0)
    assert gcs.upload(square_items()) == mav.MAV_MISSION_ACCEPTED
    assert gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, AUTO).result == mav.MAV_RESULT_ACCEPTED
    assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    state = rover.wait_for(lambda s: s.mission_complete, 15.0)
    gcs.collect(0.2)
    kinds = {m.get_type() for m in gcs.received}
    assert "MISSION_ITEM_REACHED" not in kinds and "STATUSTEXT" not in kinds
    assert {"MISSION_CURRENT", "HEARTBEAT", "MISSION_ACK"} <= kinds  # the rest passes
    # The vehicle did reach and say them: only the link lost them.
    assert state.reached == (1, 2, 3) and "Mission Complete" in [t for _s, t in state.statustexts]
    assert rover.dropped_by_type["MISSION_ITEM_REACHED"] == 3


def test_drop_types_drop_only_from_vehicle_to_ground(start_rover) -> None:  # noqa: F811
    # MISSION_COUNT goes both ways: the ground's (an upload) arrives, the vehicle's (the
    # answer to a download) does not.
    rover = start_rover(speedup=20.0, faults=FaultConfig(drop_types=frozenset({"MISSION_COUNT"})))
    gcs = connect(rover)
    assert gcs.upload(square_items()) == mav.MAV_MISSION_ACCEPTED
    assert len(rover.state.mission_items) == 4
    assert gcs.download(timeout_s=1.0) is None
    assert rover.dropped_by_type["MISSION_COUNT"] >= 1


# -- wheels blocked -------------------------------------------------------------------------

def test_blocked_wheels_stall_the_rover_while_its_autopilot_carries_on() -> None:
    vehicle = Vehicle(VehicleConfig(home_heading_deg=0.0, boot_s=0.5, ekf_delay_s=1.0))
    now_s = 0.0

    def run(seconds: float) -> list[object]:
        nonlocal now_s
        out: list[object] = []
        until_s = now_s + seconds
        while now_s < until_s:
            now_s = round(now_s + 0.05, 9)
            out += [o.message for o in vehicle.update(now_s)]
        return out

    run(1.5)
    vehicle.handle(mav.MAVLink_mission_count_message(1, 1, 3, 0), GCS, now_s)
    for item in [waypoint(i, *offset_deg(n, 0.0)) for i, n in enumerate((0.0, 20.0, 40.0))]:
        vehicle.handle(item, GCS, now_s)
    vehicle.handle(mav.MAVLink_command_long_message(
        1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, AUTO, 0, 0, 0, 0, 0), GCS, now_s)
    vehicle.handle(mav.MAVLink_command_long_message(
        1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0), GCS, now_s)
    run(4.0)
    pose = vehicle.unicycle.pose
    assert pose.speed_m_s > 1.0 and vehicle.executor.current_index == 1
    vehicle.wheels_blocked = True
    run(0.05)
    stalled = vehicle.unicycle.pose
    out = run(10.0)
    assert vehicle.unicycle.pose == stalled and stalled.speed_m_s == 0.0
    assert vehicle.mode == AUTO and vehicle.armed and vehicle.executor.running
    assert vehicle.executor.current_index == 1  # no progress, and no complaint
    assert not [m for m in out if m.get_type() == "MISSION_ITEM_REACHED"]
    speeds = [m.vx for m in out if m.get_type() == "GLOBAL_POSITION_INT"]
    assert speeds and set(speeds) == {0}
    vehicle.wheels_blocked = False
    run(60.0)
    assert vehicle.executor.complete  # freed, it drives on to the end


def test_set_wheels_blocked_over_tcp_from_another_thread(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0)
    gcs = connect(rover)
    rover.wait_for(lambda s: s.ekf_ready, 5.0)
    far = [waypoint(0, *offset_deg(0.0, 0.0)), waypoint(1, *offset_deg(200.0, 0.0))]
    assert gcs.upload(far) == mav.MAV_MISSION_ACCEPTED
    gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, AUTO)
    gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    rover.wait_for(lambda s: s.speed_m_s > 1.0, 5.0)
    blocker = threading.Thread(target=rover.set_wheels_blocked, args=(True,))
    blocker.start()
    blocker.join(timeout=5.0)
    assert not blocker.is_alive()
    first = rover.wait_for(lambda s: s.wheels_blocked and s.speed_m_s == 0.0, 2.0)
    time.sleep(0.3)  # 6 simulated seconds
    later = rover.state
    assert math.hypot(later.x_east_m - first.x_east_m, later.y_north_m - first.y_north_m) == 0.0
    assert later.mode_name == "AUTO" and later.armed and later.mission_running
    assert later.mission_current == 1 and later.reached == ()
    rover.set_wheels_blocked(False)
    rover.wait_for(lambda s: not s.wheels_blocked and s.speed_m_s > 0.5, 3.0)
