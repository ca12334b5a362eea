"""The simulated autopilot in memory with explicit time: boot, modes, arming, commands,
parameters, AUTO driving with corner cutting, fence."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.mission_server import Peer
from sitl.vehicle import AUTO, HOLD, INITIALISING, MANUAL, RTL, Vehicle, VehicleConfig

GCS = Peer(link=1, sysid=255, compid=190)
HOME = (-35.363262, 149.165237)


def offset_e7(north_m: float, east_m: float) -> tuple[int, int]:
    lat = HOME[0] + north_m / 111_320.0
    lon = HOME[1] + east_m / (111_320.0 * math.cos(math.radians(HOME[0])))
    return round(lat * 1e7), round(lon * 1e7)


def run(vehicle: Vehicle, until_s: float, now_s: float, step_s: float = 0.05) -> tuple[
        float, list[Any]]:
    out = []
    while now_s < until_s:
        now_s = round(now_s + step_s, 9)
        out += [o.message for o in vehicle.update(now_s)]
    return now_s, out


def command(vehicle: Vehicle, now_s: float, cmd: int, *params: float) -> tuple[int, list[Any]]:
    p = list(params) + [0.0] * (7 - len(params))
    out = [o.message for o in vehicle.handle(
        mav.MAVLink_command_long_message(1, 1, cmd, 0, *p), GCS, now_s)]
    ack = [m for m in out if m.get_type() == "COMMAND_ACK"]
    assert len(ack) == 1 and ack[0].command == cmd
    return ack[0].result, out


def texts(messages: list[Any]) -> list[str]:
    return [m.text for m in messages if m.get_type() == "STATUSTEXT"]


def load_mission(vehicle: Vehicle, points_m: list[tuple[float, float]], now_s: float) -> None:
    n = len(points_m) + 1
    vehicle.handle(mav.MAVLink_mission_count_message(1, 1, n, 0), GCS, now_s)
    for seq, (north, east) in enumerate([(0.0, 0.0), *points_m]):
        lat, lon = offset_e7(north, east)
        out = vehicle.handle(mav.MAVLink_mission_item_int_message(
            1, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, lat, lon, 0.0, 0), GCS, now_s)
    assert out[-1].message.type == mav.MAV_MISSION_ACCEPTED


@pytest.fixture
def vehicle() -> Vehicle:
    return Vehicle(VehicleConfig(home_lat_deg=HOME[0], home_lon_deg=HOME[1],
                                 home_heading_deg=0.0, boot_s=1.0, ekf_delay_s=3.0))


def test_boot_reports_initialising_then_manual(vehicle: Vehicle) -> None:
    _, out = run(vehicle, 0.9, 0.0)
    heartbeats = [m for m in out if m.get_type() == "HEARTBEAT"]
    assert heartbeats and all(h.custom_mode == INITIALISING for h in heartbeats)
    assert heartbeats[0].type == mav.MAV_TYPE_GROUND_ROVER
    assert heartbeats[0].autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert heartbeats[0].base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    run(vehicle, 1.2, 0.9)
    assert vehicle.mode == MANUAL


def test_auto_refused_until_ekf_ready_but_arming_accepted(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 1.5, 0.0)
    load_mission(vehicle, [(10.0, 0.0)], now)
    result, out = command(vehicle, now, mav.MAV_CMD_DO_SET_MODE, 1, AUTO)
    assert result == mav.MAV_RESULT_FAILED and "Flight mode change failed" in texts(out)
    assert vehicle.mode == MANUAL
    result, out = command(vehicle, now, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert result == mav.MAV_RESULT_ACCEPTED and "Throttle armed" in texts(out)
    now, out = run(vehicle, 3.2, now)
    assert vehicle.ekf_ready and "EKF3 IMU0 is using GPS" in texts(out)
    assert any(m.get_type() == "HOME_POSITION" for m in out)
    result, out = command(vehicle, now, mav.MAV_CMD_DO_SET_MODE, 1, AUTO)
    assert result == mav.MAV_RESULT_ACCEPTED and vehicle.mode == AUTO
    assert [m.custom_mode for m in out if m.get_type() == "HEARTBEAT"] == [AUTO]


def test_auto_without_mission_is_refused(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 3.5, 0.0)
    result, out = command(vehicle, now, mav.MAV_CMD_DO_SET_MODE, 1, AUTO)
    assert result == mav.MAV_RESULT_FAILED
    assert texts(out) == ["No Mission. Can't set AUTO.", "Flight mode change failed"]


def test_arming_in_auto_with_no_mission_is_refused_with_reason(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 3.5, 0.0)
    load_mission(vehicle, [(10.0, 0.0)], now)
    command(vehicle, now, mav.MAV_CMD_DO_SET_MODE, 1, AUTO)
    vehicle.handle(mav.MAVLink_mission_count_message(1, 1, 0, 0), GCS, now)  # empties it
    result, out = command(vehicle, now, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert result == mav.MAV_RESULT_FAILED
    assert any("requires a mission" in t for t in texts(out))
    assert not vehicle.armed


def test_set_mode_message_is_acked_as_command_11(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 3.5, 0.0)
    out = vehicle.handle(mav.MAVLink_set_mode_message(1, 1, HOLD), GCS, now)
    ack = next(o.message for o in out if o.message.get_type() == "COMMAND_ACK")
    assert (ack.command, ack.result) == (11, mav.MAV_RESULT_ACCEPTED) and vehicle.mode == HOLD


def test_set_mode_without_custom_flag_is_denied(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 3.5, 0.0)
    result, _ = command(vehicle, now, mav.MAV_CMD_DO_SET_MODE, 0, HOLD)
    assert result == mav.MAV_RESULT_DENIED


def test_unknown_command_is_unsupported(vehicle: Vehicle) -> None:
    result, _ = command(vehicle, 0.0, mav.MAV_CMD_DO_DIGICAM_CONTROL)
    assert result == mav.MAV_RESULT_UNSUPPORTED


def test_home_position_on_request(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 3.5, 0.0)
    result, out = command(vehicle, now, mav.MAV_CMD_REQUEST_MESSAGE, 242)
    home = next(m for m in out if m.get_type() == "HOME_POSITION")
    assert result == mav.MAV_RESULT_ACCEPTED and home.latitude == round(HOME[0] * 1e7)
    result, out = command(vehicle, now, mav.MAV_CMD_GET_HOME_POSITION)
    assert result == mav.MAV_RESULT_ACCEPTED
    assert any(m.get_type() == "HOME_POSITION" for m in out)


def test_parameter_protocol(vehicle: Vehicle) -> None:
    out = [o.message for o in vehicle.handle(
        mav.MAVLink_param_request_list_message(1, 1), GCS, 0.0)]
    names = {m.param_id for m in out}
    assert {"WP_RADIUS", "WP_SPEED", "FENCE_ENABLE", "OA_MARGIN_MAX", "SYSID_THISMAV"} <= names
    assert all(m.param_count == len(out) for m in out)
    out = vehicle.handle(mav.MAVLink_param_request_read_message(1, 1, b"WP_RADIUS", -1), GCS, 0)
    assert out[0].message.param_value == 2.0
    out = vehicle.handle(mav.MAVLink_param_set_message(
        1, 1, b"FENCE_ENABLE", 0.999999, mav.MAV_PARAM_TYPE_INT8), GCS, 0.0)
    assert out[0].message.param_value == 1.0  # integer kinds are rounded as ArduPilot does
    out = vehicle.handle(mav.MAVLink_param_set_message(1, 1, b"WP_SPEED", 0.1, 9), GCS, 0.0)
    assert out[0].message.param_value == pytest.approx(0.1) and out[0].message.param_value != 0.1
    assert vehicle.handle(mav.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1, 9), GCS, 0) == []


def drive_square(vehicle: Vehicle) -> tuple[float, list[Any], list[tuple[float, float]]]:
    now, _ = run(vehicle, 3.5, 0.0)
    load_mission(vehicle, [(20.0, 0.0), (20.0, 20.0), (0.0, 20.0)], now)
    command(vehicle, now, mav.MAV_CMD_DO_SET_MODE, 1, AUTO)
    command(vehicle, now, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    out: list[Any] = []
    track = []
    while now < 120 and not vehicle.executor.complete:
        now, step = run(vehicle, now + 0.05, now)
        out += step
        pose = vehicle.unicycle.pose
        track.append((pose.y_north_m, pose.x_east_m))
    return now, out, track


def test_auto_drives_waypoints_reports_and_holds_at_the_end(vehicle: Vehicle) -> None:
    now, out, _ = drive_square(vehicle)
    assert vehicle.executor.complete
    reached = [m.seq for m in out if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2, 3]  # never seq 0
    said = texts(out)
    for n in (1, 2, 3):
        assert f"Mission: {n} WP" in said and f"Reached waypoint #{n}" in said
    assert said[-1] == "Mission Complete"
    currents = {m.seq for m in out if m.get_type() == "MISSION_CURRENT"}
    assert {1, 2, 3} <= currents
    now, _ = run(vehicle, now + 5.0, now)
    assert vehicle.mode == AUTO and vehicle.unicycle.pose.speed_m_s == pytest.approx(0.0)


def test_auto_cuts_corners_within_wp_radius(vehicle: Vehicle) -> None:
    _, _, track = drive_square(vehicle)
    corner = (20.0, 0.0)
    closest_m = min(math.hypot(n - corner[0], e - corner[1]) for n, e in track)
    # it turns once within WP_RADIUS (2 m) of the corner, so it never drives over it ...
    assert 0.5 < closest_m <= 2.0
    # ... and the track comes inside the planned legs at the corner
    assert any(18.0 < n < 19.9 and 0.3 < e < 2.0 for n, e in track)


def test_wp_speed_limits_speed(vehicle: Vehicle) -> None:
    vehicle.params.set("WP_SPEED", 1.0)
    now, _, _ = drive_square(vehicle)
    assert vehicle.executor.complete and now > 55.0  # about 60 m at 1 m/s (2 m/s: ~35 s)


def test_set_current_item(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 3.5, 0.0)
    load_mission(vehicle, [(20.0, 0.0), (20.0, 20.0)], now)
    result, out = command(vehicle, now, mav.MAV_CMD_DO_SET_MISSION_CURRENT, 2)
    assert result == mav.MAV_RESULT_ACCEPTED
    assert [m.seq for m in out if m.get_type() == "MISSION_CURRENT"] == [2]
    result, _ = command(vehicle, now, mav.MAV_CMD_DO_SET_MISSION_CURRENT, 9)
    assert result == mav.MAV_RESULT_DENIED  # ArduPilot: not a valid index
    out = vehicle.handle(mav.MAVLink_mission_set_current_message(1, 1, 1), GCS, now)
    assert [o.message.seq for o in out] == [1]


def test_mission_start_enters_auto(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 3.5, 0.0)
    load_mission(vehicle, [(5.0, 0.0)], now)
    result, _ = command(vehicle, now, mav.MAV_CMD_MISSION_START)
    assert result == mav.MAV_RESULT_ACCEPTED and vehicle.mode == AUTO


def test_fence_breach_triggers_rtl(vehicle: Vehicle) -> None:
    now, _ = run(vehicle, 3.5, 0.0)
    vehicle.params.set("FENCE_ENABLE", 1)
    vehicle.params.set("FENCE_TYPE", 2)
    vehicle.params.set("FENCE_RADIUS", 10.0)
    load_mission(vehicle, [(30.0, 0.0)], now)
    command(vehicle, now, mav.MAV_CMD_DO_SET_MODE, 1, AUTO)
    command(vehicle, now, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    now, out = run(vehicle, now + 20.0, now)
    assert "Circle fence breached" in texts(out)
    assert vehicle.mode == RTL and vehicle.events.fence_breaches
