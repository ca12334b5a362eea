"""The GCS failsafe of the simulated rover, as ArduPilot Rover's: heartbeats from the ground
station's system id, FS_GCS_TIMEOUT then FS_TIMEOUT of silence, FS_ACTION, FS_GCS_ENABLE 2
continuing AUTO, not in HOLD or RTL, "GCS Failsafe Cleared" when heartbeats return."""

from __future__ import annotations

import pytest
from sitl_fixtures import start_rover  # noqa: F401 (a fixture)
from sitl_safety_bench import Bench, bench

from sitl.mission_server import Peer
from sitl.vehicle import AUTO, HOLD, RTL

LONG_ROUTE = [(0.0, 300.0)]
GCS_TIMEOUT_S = 5.0  # FS_GCS_TIMEOUT's default
FS_TIMEOUT_S = 1.5  # FS_TIMEOUT's default


def driving(**params: float) -> Bench:
    """A rover driving a long mission in AUTO, hearing its ground station every second."""
    b = bench(params=params)
    b.heartbeat_every_s = 1.0
    b.drive_auto(LONG_ROUTE)
    b.run_until(b.now_s + 5.0)
    assert b.vehicle.mode == AUTO
    return b


def silence(b: Bench) -> float:
    """The ground station stops its heartbeats; returns when the last one was sent."""
    last_s = b.vehicle.gcs_failsafe.last_heard_s
    assert last_s is not None
    b.heartbeat_every_s = None
    return last_s


def test_off_by_default_nothing_happens() -> None:
    b = driving()
    silence(b)
    b.run_until(b.now_s + 30.0)
    assert b.vehicle.mode == AUTO and not b.said("GCS Failsafe")


def test_triggers_after_gcs_timeout_and_fs_timeout_then_takes_fs_action() -> None:
    b = driving(FS_GCS_ENABLE=1)  # FS_ACTION 2: HOLD
    last_s = silence(b)
    due_s = last_s + GCS_TIMEOUT_S + FS_TIMEOUT_S
    b.run_until(due_s - 0.1)
    assert b.vehicle.mode == AUTO and not b.said("GCS Failsafe")
    b.run_until(due_s + 0.3)
    [at_s] = b.said("GCS Failsafe")
    assert due_s < at_s <= due_s + 0.2
    assert b.vehicle.mode == HOLD and b.vehicle.armed
    b.heartbeat_every_s = 1.0  # the ground station is back
    b.run_until(b.now_s + 2.0)
    assert b.said("GCS Failsafe Cleared") and b.vehicle.mode == HOLD  # the mode stays


def test_shorter_timeouts_are_read_from_the_parameters() -> None:
    b = driving(FS_GCS_ENABLE=1, FS_GCS_TIMEOUT=2.0, FS_TIMEOUT=0.5)
    last_s = silence(b)
    b.run_until(last_s + 3.0)
    [at_s] = b.said("GCS Failsafe")
    assert last_s + 2.5 < at_s <= last_s + 2.7


def test_fs_action_1_returns() -> None:
    b = driving(FS_GCS_ENABLE=1, FS_ACTION=1)
    silence(b)
    b.run_until(b.now_s + 10.0)
    assert b.vehicle.mode == RTL


def test_fs_action_5_disarms() -> None:
    b = driving(FS_GCS_ENABLE=1, FS_ACTION=5)
    silence(b)
    b.run_until(b.now_s + 10.0)
    assert not b.vehicle.armed and b.said("Throttle disarmed")


def test_enable_2_continues_the_mission_in_auto() -> None:
    b = driving(FS_GCS_ENABLE=2, FS_ACTION=1)
    silence(b)
    north_m = b.here[1]
    b.run_until(b.now_s + 15.0)
    assert b.said("GCS Failsafe") and b.said("Failsafe - Continuing Auto Mode")
    assert b.vehicle.mode == AUTO and b.here[1] > north_m + 10.0


def test_enable_2_outside_auto_takes_the_action() -> None:
    b = driving(FS_GCS_ENABLE=2, FS_ACTION=1)
    b.set_mode(0)  # MANUAL
    silence(b)
    b.run_until(b.now_s + 10.0)
    assert b.vehicle.mode == RTL and not b.said("Failsafe - Continuing Auto Mode")


def test_not_in_hold_unless_fs_options_says_so() -> None:
    b = driving(FS_GCS_ENABLE=1, FS_ACTION=1)
    b.set_mode(HOLD)
    silence(b)
    b.run_until(b.now_s + 15.0)
    assert b.vehicle.mode == HOLD and not b.said("GCS Failsafe")
    b = driving(FS_GCS_ENABLE=1, FS_ACTION=1, FS_OPTIONS=1)
    b.set_mode(HOLD)
    silence(b)
    b.run_until(b.now_s + 15.0)
    assert b.vehicle.mode == RTL and b.said("GCS Failsafe")


def test_a_vehicle_that_never_heard_a_ground_station_never_fails_safe() -> None:
    b = bench(params={"FS_GCS_ENABLE": 1})
    b.drive_auto(LONG_ROUTE)  # commands, but no heartbeat
    b.run_until(b.now_s + 30.0)
    assert b.vehicle.mode == AUTO and not b.said("GCS Failsafe")


@pytest.mark.parametrize("sysid", [1, 254])
def test_heartbeats_from_another_system_do_not_count(sysid: int) -> None:
    b = driving(FS_GCS_ENABLE=1)
    silence(b)
    other = Peer(link=1, sysid=sysid, compid=190)
    for _ in range(12):
        b.heartbeat(other)
        b.run_until(b.now_s + 1.0)
    assert b.vehicle.mode == HOLD


def test_the_ground_station_id_is_a_parameter() -> None:
    b = bench(params={"FS_GCS_ENABLE": 1, "MAV_GCS_SYSID": 254})
    b.drive_auto(LONG_ROUTE)
    own = Peer(link=1, sysid=254, compid=190)
    for _ in range(12):
        b.heartbeat(own)
        b.run_until(b.now_s + 1.0)
    assert b.vehicle.mode == AUTO  # heard all along
    b.run_until(b.now_s + 8.0)
    assert b.vehicle.mode == HOLD


def test_a_reboot_forgets_the_ground_station() -> None:
    b = driving(FS_GCS_ENABLE=1)
    b.vehicle.reboot(b.now_s)
    silence_s = b.now_s
    b.heartbeat_every_s = None
    b.run_until(silence_s + 20.0)
    assert not b.said("GCS Failsafe")


def test_over_a_socket_a_silent_ground_station_trips_it(start_rover) -> None:  # noqa: F811
    # The runtime hands the ground station's heartbeats to the vehicle with its system id.
    from pymavlink.dialects.v20 import ardupilotmega as mav
    from sitl_fixtures import connect

    from sitl import ManualClock

    clock = ManualClock()
    rover = start_rover(clock=clock, params={"FS_GCS_ENABLE": 1, "FS_ACTION": 2})
    client = connect(rover)
    clock.advance(1.0)
    rover.wait_for(lambda s: s.mode_name == "MANUAL", timeout_s=2.0)
    for _ in range(3):
        client.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 8, 0, 0, 0, 3))
        rover.wait_for(lambda s: rover.vehicle.gcs_failsafe.last_heard_s is not None,
                       timeout_s=2.0)
        clock.advance(1.0)
    assert rover.state.mode_name == "MANUAL"
    clock.advance(GCS_TIMEOUT_S + FS_TIMEOUT_S + 0.5)
    state = rover.wait_for(lambda s: s.mode_name == "HOLD", timeout_s=2.0)
    assert "GCS Failsafe" in [text for _t, text in state.statustexts]
