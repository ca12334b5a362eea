"""The simulated rover's mission server, in memory with an explicit clock: one test per
ArduPilot behaviour (shared/docs/MAVLINK.md)."""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.mission_server import FENCE, MISSION, RALLY, MissionServer, MissionServerConfig, Peer

GCS = Peer(link=1, sysid=255, compid=190)
OTHER_GCS = Peer(link=2, sysid=254, compid=190)
LAT_E7, LON_E7 = -353632620, 1491652370


def item(seq: int, *, lat_e7: int = LAT_E7, lon_e7: int = LON_E7, alt_m: float = 10.0,
         frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command: int = 16,
         params: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0), mission_type: int = MISSION,
         target: tuple[int, int] = (1, 1)) -> Any:
    return mav.MAVLink_mission_item_int_message(
        *target, seq, frame, command, 0, 1, *params, lat_e7, lon_e7 + 1000 * seq, alt_m,
        mission_type)


def count(n: int, mission_type: int = MISSION) -> Any:
    return mav.MAVLink_mission_count_message(1, 1, n, mission_type)


def kinds(out: list[Any]) -> list[str]:
    return [o.message.get_type() for o in out]


def acks(out: list[Any]) -> list[int]:
    return [o.message.type for o in out if o.message.get_type() == "MISSION_ACK"]


def texts(out: list[Any]) -> list[str]:
    return [o.message.text for o in out if o.message.get_type() == "STATUSTEXT"]


def upload(server: MissionServer, n: int, now_s: float = 0.0, mission_type: int = MISSION,
           make: Any = item) -> list[Any]:
    out = server.handle(count(n, mission_type), GCS, now_s)
    for seq in range(n):
        out += server.handle(make(seq, mission_type=mission_type), GCS, now_s)
    return out


def read_back(server: MissionServer, mission_type: int = MISSION) -> list[Any]:
    out = server.handle(mav.MAVLink_mission_request_list_message(1, 1, mission_type), GCS, 0.0)
    n = out[0].message.count
    items = []
    for seq in range(n):
        reply = server.handle(
            mav.MAVLink_mission_request_int_message(1, 1, seq, mission_type), GCS, 0.0)
        items.append(reply[-1].message)
    return items


@pytest.fixture
def server() -> MissionServer:
    s = MissionServer()
    s.set_home(LAT_E7, LON_E7, 584.0)
    return s


def test_upload_requests_items_with_deprecated_mission_request(server: MissionServer) -> None:
    out = server.handle(count(3), GCS, 0.0)
    assert kinds(out) == ["MISSION_REQUEST"]
    assert (out[0].message.seq, out[0].message.target_system, out[0].link) == (0, 255, 1)
    out = server.handle(item(0), GCS, 0.1)
    assert kinds(out) == ["MISSION_REQUEST"] and out[0].message.seq == 1


def test_request_int_option_requests_with_mission_request_int() -> None:
    server = MissionServer(MissionServerConfig(request_int=True))
    assert kinds(server.handle(count(2), GCS, 0.0)) == ["MISSION_REQUEST_INT"]


def test_complete_upload_acks_accepted_with_flight_plan_received(server: MissionServer) -> None:
    out = upload(server, 3)
    assert acks(out) == [mav.MAV_MISSION_ACCEPTED]
    assert "Flight plan received" in texts(out)
    assert server.count() == 3 and not server.uploading()


def test_silence_re_requests_same_seq_about_every_second(server: MissionServer) -> None:
    server.handle(count(3), GCS, 0.0)
    server.handle(item(0), GCS, 0.0)
    assert server.update(0.9) == []
    deadline = server.next_deadline_s()
    assert deadline is not None and 1.0 <= deadline <= 1.01
    out = server.update(deadline)
    assert kinds(out) == ["MISSION_REQUEST"] and out[0].message.seq == 1
    assert server.update(deadline + 0.5) == []
    assert kinds(server.update(deadline + 1.01)) == ["MISSION_REQUEST"]


def test_eight_seconds_without_item_cancels_with_upload_timeout_text(
        server: MissionServer) -> None:
    server.handle(count(3), GCS, 0.0)
    now = 0.0
    requests = 0
    out: list[Any] = []
    while now < 10.0 and not acks(out):
        now = server.next_deadline_s() or 99.0
        out = server.update(now)
        requests += kinds(out).count("MISSION_REQUEST")
    assert acks(out) == [mav.MAV_MISSION_OPERATION_CANCELLED]
    assert texts(out) == ["Mission upload timeout"]
    assert 8.0 < now < 8.1 and requests == 7
    assert not server.uploading() and server.next_deadline_s() is None


def test_count_truncates_at_once_and_aborted_upload_leaves_items_mixed(
        server: MissionServer) -> None:
    upload(server, 5)
    old = read_back(server)
    server.handle(count(4), GCS, 10.0)
    assert server.count() == 4  # truncated before any item arrived
    server.handle(item(0, alt_m=1.0), GCS, 10.0)
    server.handle(item(1, alt_m=77.0), GCS, 10.0)
    server.update(30.0)  # the upload times out
    now = read_back(server)
    assert len(now) == 4
    assert now[1].z == pytest.approx(77.0)  # new
    assert now[2].z == old[2].z and now[3].y == old[3].y  # old


def test_duplicate_item_gets_invalid_sequence_and_upload_goes_on(server: MissionServer) -> None:
    server.handle(count(3), GCS, 0.0)
    server.handle(item(0), GCS, 0.0)
    out = server.handle(item(0), GCS, 0.1)  # duplicate
    assert acks(out) == [mav.MAV_MISSION_INVALID_SEQUENCE] and server.uploading()
    out = server.handle(item(2), GCS, 0.1)  # early
    assert acks(out) == [mav.MAV_MISSION_INVALID_SEQUENCE]
    server.handle(item(1), GCS, 0.2)
    assert acks(server.handle(item(2), GCS, 0.3)) == [mav.MAV_MISSION_ACCEPTED]


def test_unsupported_frame_ends_upload(server: MissionServer) -> None:
    server.handle(count(3), GCS, 0.0)
    server.handle(item(0), GCS, 0.0)
    out = server.handle(item(1, frame=mav.MAV_FRAME_LOCAL_NED), GCS, 0.1)
    assert acks(out) == [mav.MAV_MISSION_UNSUPPORTED_FRAME]
    assert not server.uploading()


def test_unknown_command_gets_unsupported(server: MissionServer) -> None:
    server.handle(count(2), GCS, 0.0)
    server.handle(item(0), GCS, 0.0)
    assert acks(server.handle(item(1, command=31000), GCS, 0.0)) == [mav.MAV_MISSION_UNSUPPORTED]


def test_float_mission_item_is_accepted_with_warning_and_loses_precision(
        server: MissionServer) -> None:
    server.handle(count(2), GCS, 0.0)
    server.handle(item(0), GCS, 0.0)
    lat, lon = -35.36326212345, 149.16523712345
    out = server.handle(mav.MAVLink_mission_item_message(
        1, 1, 1, 3, 16, 0, 1, 0, 0, 0, 0, lat, lon, 5.0, 0), GCS, 0.0)
    assert acks(out) == [mav.MAV_MISSION_ACCEPTED]
    assert "got MISSION_ITEM; GCS should send MISSION_ITEM_INT" in texts(out)
    stored = server.items()[1]
    assert stored.lat_e7 != round(lat * 1e7)  # single precision: metres off at this latitude
    assert abs(stored.lat_e7 - round(lat * 1e7)) < 100


def test_items_addressed_to_component_zero_are_accepted(server: MissionServer) -> None:
    server.handle(mav.MAVLink_mission_count_message(1, 0, 2, 0), GCS, 0.0)
    server.handle(item(0, target=(1, 0)), GCS, 0.0)
    assert acks(server.handle(item(1, target=(1, 0)), GCS, 0.0)) == [mav.MAV_MISSION_ACCEPTED]


def test_messages_for_another_system_are_ignored(server: MissionServer) -> None:
    assert server.handle(mav.MAVLink_mission_count_message(7, 1, 2, 0), GCS, 0.0) == []


def test_count_above_capacity_gets_no_space_and_text(server: MissionServer) -> None:
    out = server.handle(count(656), GCS, 0.0)
    assert acks(out) == [mav.MAV_MISSION_NO_SPACE]
    assert texts(out) == ["Only 655 items are supported"]
    assert acks(upload(server, 655)) == [mav.MAV_MISSION_ACCEPTED]


def test_second_gcs_is_denied_during_an_upload(server: MissionServer) -> None:
    server.handle(count(3), GCS, 0.0)
    assert acks(server.handle(count(2), OTHER_GCS, 0.1)) == [mav.MAV_MISSION_DENIED]
    server.handle(item(0), GCS, 0.1)
    assert acks(server.handle(item(1), OTHER_GCS, 0.2)) == [mav.MAV_MISSION_DENIED]
    clear = mav.MAVLink_mission_clear_all_message(1, 1, 0)
    assert acks(server.handle(clear, OTHER_GCS, 0.2)) == [mav.MAV_MISSION_DENIED]
    server.handle(item(1), GCS, 0.3)
    assert acks(server.handle(item(2), GCS, 0.4)) == [mav.MAV_MISSION_ACCEPTED]


def test_downloads_and_partial_writes_are_denied_during_an_upload(
        server: MissionServer) -> None:
    server.handle(count(3), GCS, 0.0)
    for message in (mav.MAVLink_mission_request_list_message(1, 1, 0),
                    mav.MAVLink_mission_request_int_message(1, 1, 0, 0),
                    mav.MAVLink_mission_write_partial_list_message(1, 1, 0, 0, 0)):
        assert acks(server.handle(message, OTHER_GCS, 0.1)) == [mav.MAV_MISSION_DENIED]
    list_request = mav.MAVLink_mission_request_list_message(1, 1, 0)
    assert acks(server.handle(list_request, GCS, 0.1)) == [mav.MAV_MISSION_DENIED]


def test_uploader_may_restart_with_a_new_count(server: MissionServer) -> None:
    server.handle(count(5), GCS, 0.0)
    server.handle(item(0), GCS, 0.0)
    out = server.handle(count(2), GCS, 0.5)
    assert kinds(out) == ["MISSION_REQUEST"] and out[0].message.seq == 0
    server.handle(item(0), GCS, 0.6)
    assert acks(server.handle(item(1), GCS, 0.7)) == [mav.MAV_MISSION_ACCEPTED]


def test_read_back_rounding_matches_ardupilot(server: MissionServer) -> None:
    server.handle(count(2), GCS, 0.0)
    server.handle(item(0, lat_e7=1, lon_e7=2, alt_m=99.0), GCS, 0.0)
    server.handle(item(1, alt_m=12.3456, params=(3.7, 5.0, 6.0, 7.0),
                       frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT), GCS, 0.0)
    home, wp = read_back(server)
    # item 0 reads back as the current home, frame 0, whatever was uploaded
    assert (home.x, home.y, home.frame, home.z) == (LAT_E7, LON_E7, 0, pytest.approx(584.0))
    assert wp.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 6 reads back as 3
    assert wp.autocontinue == 1
    assert (wp.param1, wp.param2, wp.param3, wp.param4) == (3.0, 0.0, 0.0, 0.0)
    assert wp.z == pytest.approx(12.34, abs=1e-5)  # whole centimetres, truncated
    assert (wp.x, wp.y) == (LAT_E7, LON_E7 + 1000)


def test_global_int_frame_reads_back_as_global(server: MissionServer) -> None:
    server.handle(count(2), GCS, 0.0)
    server.handle(item(0), GCS, 0.0)
    server.handle(item(1, frame=mav.MAV_FRAME_GLOBAL_INT), GCS, 0.0)
    assert read_back(server)[1].frame == mav.MAV_FRAME_GLOBAL


def test_count_one_into_empty_mission_reads_back_as_two_items(server: MissionServer) -> None:
    assert server.count() == 0
    upload(server, 1)
    assert len(read_back(server)) == 2


def test_count_zero_clears(server: MissionServer) -> None:
    upload(server, 3)
    out = server.handle(count(0), GCS, 0.0)
    assert acks(out) == [mav.MAV_MISSION_ACCEPTED] and server.count() == 0


def test_write_partial_list_replaces_a_range(server: MissionServer) -> None:
    upload(server, 4)
    out = server.handle(mav.MAVLink_mission_write_partial_list_message(1, 1, 2, 3, 0), GCS, 0.0)
    assert kinds(out) == ["MISSION_REQUEST"] and out[0].message.seq == 2
    server.handle(item(2, alt_m=42.0), GCS, 0.0)
    assert acks(server.handle(item(3, alt_m=43.0), GCS, 0.0)) == [mav.MAV_MISSION_ACCEPTED]
    zs = [m.z for m in read_back(server)]
    assert zs[2:] == [42.0, 43.0] and zs[1] == 10.0


def test_write_partial_list_out_of_range_is_rejected(server: MissionServer) -> None:
    upload(server, 3)
    out = server.handle(mav.MAVLink_mission_write_partial_list_message(1, 1, 2, 9, 0), GCS, 0.0)
    assert acks(out) == [mav.MAV_MISSION_ERROR]
    assert texts(out) == ["Flight plan update rejected"]


def test_clear_all_clears_and_is_refused_while_mission_runs(server: MissionServer) -> None:
    upload(server, 3)
    clear = mav.MAVLink_mission_clear_all_message(1, 1, 0)
    server.mission_running = True
    assert acks(server.handle(clear, GCS, 0.0)) == [mav.MAV_MISSION_ERROR]
    server.mission_running = False
    assert acks(server.handle(clear, GCS, 0.0)) == [mav.MAV_MISSION_ACCEPTED]
    assert server.count() == 0


def test_request_beyond_end_sends_count_then_invalid_sequence(server: MissionServer) -> None:
    upload(server, 2)
    out = server.handle(mav.MAVLink_mission_request_int_message(1, 1, 5, 0), GCS, 0.0)
    assert kinds(out) == ["MISSION_COUNT", "MISSION_ACK"]
    assert out[0].message.count == 2 and acks(out) == [mav.MAV_MISSION_INVALID_SEQUENCE]


def test_home_is_readable_from_an_empty_mission(server: MissionServer) -> None:
    out = server.handle(mav.MAVLink_mission_request_int_message(1, 1, 0, 0), GCS, 0.0)
    assert kinds(out) == ["MISSION_ITEM_INT"] and out[0].message.x == LAT_E7


def test_float_download_answers_mission_item_with_warning(server: MissionServer) -> None:
    upload(server, 2)
    out = server.handle(mav.MAVLink_mission_request_message(1, 1, 1, 0), GCS, 0.0)
    assert kinds(out) == ["STATUSTEXT", "MISSION_ITEM"]
    assert out[1].message.x == pytest.approx(LAT_E7 * 1e-7, abs=1e-6)


def test_item_outside_an_upload_gets_error(server: MissionServer) -> None:
    assert acks(server.handle(item(0), GCS, 0.0)) == [mav.MAV_MISSION_ERROR]


def test_bad_latitude_is_invalid_param5(server: MissionServer) -> None:
    server.handle(count(2), GCS, 0.0)
    server.handle(item(0), GCS, 0.0)
    out = server.handle(item(1, lat_e7=950_000_000), GCS, 0.0)
    assert acks(out) == [mav.MAV_MISSION_INVALID_PARAM5_X]


def fence_vertex(seq: int, n: int = 4, *, mission_type: int = FENCE) -> Any:
    corners = [(0, 0), (0, 5000), (5000, 5000), (5000, 0)]
    dlat, dlon = corners[seq % 4]
    return mav.MAVLink_mission_item_int_message(
        1, 1, seq, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        0, 1, float(n), 0, 0, 0, LAT_E7 + dlat, LON_E7 + dlon, 0.0, mission_type)


def test_fence_upload_is_atomic(server: MissionServer) -> None:
    assert acks(upload(server, 4, mission_type=FENCE, make=fence_vertex)) == [
        mav.MAV_MISSION_ACCEPTED]
    before = server.items(FENCE)
    server.handle(count(4, FENCE), GCS, 1.0)
    server.handle(fence_vertex(0), GCS, 1.0)
    assert server.items(FENCE) == before  # nothing replaced until the upload completes
    out = server.update(20.0)
    assert texts(out) == ["Fence upload timeout"]
    assert acks(out) == [mav.MAV_MISSION_OPERATION_CANCELLED]
    assert server.items(FENCE) == before
    fence = read_back(server, FENCE)
    assert [f.param1 for f in fence] == [4.0] * 4 and fence[0].mission_type == FENCE


def test_fence_with_inconsistent_polygon_is_refused(server: MissionServer) -> None:
    out = upload(server, 3, mission_type=FENCE, make=fence_vertex)  # says 4, has 3
    assert acks(out) == [mav.MAV_MISSION_ERROR]
    assert server.items(FENCE) == ()


def rally_point(seq: int, *, mission_type: int = RALLY,
                frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) -> Any:
    return mav.MAVLink_mission_item_int_message(
        1, 1, seq, frame, mav.MAV_CMD_NAV_RALLY_POINT, 0, 1, 0, 0, 0, 0,
        LAT_E7, LON_E7 + seq, 15.7, mission_type)


def test_rally_points_upload_and_read_back(server: MissionServer) -> None:
    out = upload(server, 2, mission_type=RALLY, make=rally_point)
    assert acks(out) == [mav.MAV_MISSION_ACCEPTED] and "Rally points received" in texts(out)
    points = read_back(server, RALLY)
    assert [p.z for p in points] == [15.0, 15.0] and points[0].frame == 3


def test_rally_point_needs_relative_frame(server: MissionServer) -> None:
    server.handle(count(1, RALLY), GCS, 0.0)
    out = server.handle(rally_point(0, frame=mav.MAV_FRAME_GLOBAL_INT), GCS, 0.0)
    assert acks(out) == [mav.MAV_MISSION_UNSUPPORTED_FRAME]


def test_mission_types_are_independent(server: MissionServer) -> None:
    server.handle(count(3), GCS, 0.0)
    assert acks(upload(server, 4, mission_type=FENCE, make=fence_vertex)) == [
        mav.MAV_MISSION_ACCEPTED]
    assert server.uploading(MISSION)


def test_unknown_mission_type_is_unsupported(server: MissionServer) -> None:
    out = server.handle(count(2, mission_type=7), GCS, 0.0)
    assert acks(out) == [mav.MAV_MISSION_UNSUPPORTED]
